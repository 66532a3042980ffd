"""``bag_record``: record ROS 2 topics to a rosbag2 bag (MCAP, or SQLite3 .db3) with rosbags.

    bag_record -o BAG [--storage mcap|sqlite3] [--depth N] [--use-sim-time] TOPIC[:TYPE] ...
               [--ros-args ...]

Each topic is subscribed (raw CDR, nothing decoded) once a publisher of it is discovered,
with a QoS that matches every publisher seen then (reliable / transient_local only when all
are), and its publishers' QoS is stored in metadata.yaml as rosbag2 does. A record's
timestamp is the receive time on this node's clock (``--use-sim-time`` or
``-p use_sim_time:=true``: /clock time). The message's own header stamp is left as sent.

Counts per topic: received (callbacks), written, write failures, and the DDS
``message_lost`` count (samples the middleware knows it dropped before delivery). SIGINT or
SIGTERM stops the recording: the subscriptions are destroyed, the counts stored in the
bag's custom_data (key ``tps_lab.counts``, JSON), the storage closed and metadata.yaml
written. One summary line per topic, then a total line, go to stdout.

Exit codes: 0 clean; 1 some message was lost (failed write or DDS loss) or a listed topic
was never published; 2 bad arguments (the message names them).
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from typing import List, Optional

from tps_shell.params import BOOL, INT, STRING, ParamSpec, add_options, parse_options

EXIT_OK, EXIT_LOSS, EXIT_BAD_ARGS = 0, 1, 2
DISCOVERY_PERIOD_S = 0.2

OPTIONS = (
    ParamSpec("storage", STRING, "storage plugin: mcap or sqlite3 (.db3)", "mcap",
              choices=("mcap", "sqlite3")),
    ParamSpec("depth", INT, "subscription queue depth per topic", 100, 1, 100000),
    ParamSpec("use_sim_time", BOOL, "stamp records with /clock time (same as -p "
              "use_sim_time:=true)", False),
)


def parse_args(argv: List[str]):
    p = argparse.ArgumentParser(prog="bag_record", description="Record ROS 2 topics to a rosbag2 "
                                "bag (MCAP by default) with rosbags.")
    p.add_argument("topics", nargs="+", metavar="TOPIC[:TYPE]",
                   help="topics to record; ':pkg/msg/Type' checks the type (else from the graph)")
    p.add_argument("-o", "--output", required=True, help="bag directory to create (must not exist)")
    add_options(p, OPTIONS)
    args = p.parse_args(argv)
    for name, value in parse_options(p, args, OPTIONS).items():
        setattr(args, name, value)
    wanted = {}
    for item in args.topics:
        topic, _, msgtype = item.partition(":")
        if not topic:
            p.error(f"topic {item!r}: empty name")
        wanted[topic] = msgtype or None
    args.wanted = wanted
    return args


def make_recorder(args):
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from tps_shell.runtime import LogThrottle

    from tps_sim_bridge.bags.io import BagError, BagWriter
    from tps_sim_bridge.bags.ros_shell import message_class, offered_qos, subscription_qos

    class Recorder(Node):
        def __init__(self):
            overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] \
                if args.use_sim_time else []
            super().__init__("bag_record", parameter_overrides=overrides)
            self.writer = BagWriter(args.output, args.storage)
            self.wanted = {self.resolve_topic_name(t): ty for t, ty in args.wanted.items()}
            self.subs = {}
            self.types = {}
            self.received, self.written, self.failed, self.dds_lost = (Counter() for _ in range(4))
            self.errors = []
            self._throttle = LogThrottle()
            self.create_timer(DISCOVERY_PERIOD_S, self._discover,
                              clock=rclpy.clock.Clock())  # discovery on wall time, also with sim time
            print(f"bag_record: writing {args.output} ({args.storage}); waiting for "
                  f"{', '.join(sorted(self.wanted))}", flush=True)
            self._discover()

        def _discover(self):
            graph = dict(self.get_topic_names_and_types())
            for topic, given in self.wanted.items():
                if topic in self.subs or topic not in graph:
                    continue
                pubs = self.get_publishers_info_by_topic(topic)
                if not pubs:
                    continue
                types = graph[topic]
                if given is not None and given not in types:
                    msg = f"{topic}: publishers offer {types}, not the requested {given}"
                    if msg not in self.errors:
                        self.errors.append(msg)
                        self.get_logger().error(msg)
                    continue
                if given is None and len(types) > 1:
                    msg = f"{topic}: several types {types}; name one with TOPIC:TYPE"
                    if msg not in self.errors:
                        self.errors.append(msg)
                        self.get_logger().error(msg)
                    continue
                self._subscribe(topic, given or types[0], pubs)

        def _subscribe(self, topic, msgtype, pubs):
            try:
                cls = message_class(msgtype)
                self.writer.add_topic(topic, msgtype, offered_qos(pubs))
            except BagError as err:
                self.errors.append(str(err))
                self.get_logger().error(str(err))
                self.wanted[topic] = msgtype  # do not retry every period
                self.subs[topic] = None
                return
            qos = subscription_qos(pubs, args.depth)
            cb = (lambda data, t=topic: self._on_message(t, data))
            events = SubscriptionEventCallbacks(
                message_lost=lambda info, t=topic: self._on_lost(t, info))
            try:
                sub = self.create_subscription(cls, topic, cb, qos, raw=True,
                                               event_callbacks=events)
            except UnsupportedEventTypeError:  # an rmw without the message_lost event
                self.get_logger().warning(f"{topic}: the rmw reports no message_lost events")
                sub = self.create_subscription(cls, topic, cb, qos, raw=True)
            self.subs[topic] = sub
            self.types[topic] = msgtype
            print(f"bag_record: recording {topic} ({msgtype}, {qos.reliability.name.lower()}, "
                  f"{qos.durability.name.lower()})", flush=True)

        def _on_message(self, topic, data):
            self.received[topic] += 1
            try:
                self.writer.write(topic, self.get_clock().now().nanoseconds, data)
            except Exception as err:  # a full disk, a closed storage: count it, say it
                self.failed[topic] += 1
                if self._throttle(topic):
                    self.get_logger().error(f"{topic}: write failed: {err}")
                return
            self.written[topic] += 1

        def _on_lost(self, topic, info):
            self.dds_lost[topic] += int(info.total_count_change)

        def finish(self) -> int:
            """Stop subscribing, store the counts, close the bag, print the summary."""
            for sub in self.subs.values():
                if sub is not None:
                    self.destroy_subscription(sub)
            counts = {t: {"received": self.received[t], "written": self.written[t],
                          "write_failed": self.failed[t], "dds_lost": self.dds_lost[t],
                          "subscribed": self.subs.get(t) is not None}
                      for t in sorted(self.wanted)}
            self.writer.set_custom_data("tps_lab.counts", json.dumps(counts, sort_keys=True))
            self.writer.close()
            bad = bool(self.errors)
            for t, c in counts.items():
                lost = c["write_failed"] + c["dds_lost"]
                note = "" if c["subscribed"] else " NEVER PUBLISHED (not in the bag)"
                bad |= lost > 0 or not c["subscribed"]
                print(f"bag_record summary: {t} received={c['received']} written={c['written']} "
                      f"lost={lost} (write_failed={c['write_failed']} dds_lost={c['dds_lost']})"
                      f"{note}", flush=True)
            total = {k: sum(c[k] for c in counts.values())
                     for k in ("received", "written", "write_failed", "dds_lost")}
            print(f"bag_record summary: total received={total['received']} "
                  f"written={total['written']} lost={total['write_failed'] + total['dds_lost']} "
                  f"bag={args.output} storage={args.storage}", flush=True)
            for e in self.errors:
                print(f"bag_record: error: {e}", file=sys.stderr, flush=True)
            return EXIT_LOSS if bad else EXIT_OK

    return Recorder, rclpy


def main(argv: Optional[List[str]] = None) -> int:
    """Console script ``bag_record``."""
    from rclpy.utilities import remove_ros_args

    from tps_shell.runtime import run_node, spin_until_signalled

    from tps_sim_bridge.bags.io import BagError

    argv = sys.argv if argv is None else ["bag_record", *argv]
    args = parse_args(remove_ros_args(argv)[1:])
    Recorder, _ = make_recorder(args)

    def record(node, executor, signals) -> int:
        try:
            spin_until_signalled(node, executor, signals)
            print("bag_record: stopped: closing the bag", flush=True)
            return node.finish()
        finally:
            if not node.writer.closed:  # an exception above: still leave a readable bag
                node.writer.close()

    return run_node("bag_record", Recorder, argv, record, start_failures={BagError: EXIT_BAD_ARGS})


if __name__ == "__main__":
    sys.exit(main())
