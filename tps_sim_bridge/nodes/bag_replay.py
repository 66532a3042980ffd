"""``bag_replay``: publish a recorded bag again, or shadow-run the controller on it.

    bag_replay BAG [--rate R] [--topics T ...] [--clock] [--wait-for-subscribers S] [--ros-args ...]
    bag_replay BAG --shadow PARAMS.yaml [PARAMS.yaml ...] [--namespace NS] [--set name=value ...]
               [--tolerance TOL] [--json FILE]

Replay publishes every record (raw CDR, unchanged: header stamps stay as recorded) at its
recorded receive time: record k goes out (log_k - log_0) / R after the first, on this
machine's monotonic clock. ``--rate 0`` means as fast as possible. ``--clock`` also
publishes rosgraph_msgs/Clock = the record's receive time before each record (a recorded
/clock topic is then not replayed), and without an explicit ``--rate`` it replays as fast
as possible: nodes with use_sim_time follow /clock, not the wall clock. Best-effort
subscribers may drop messages at full speed; give ``--rate`` for a loss-free offline run.
Each topic is published with the QoS its first recorded publisher offered (metadata).

``--shadow`` runs no ROS at all: it rebuilds the controller from the parameter files
(tps_sim_bridge.bags.shadow), feeds it the recorded odometry at the recorded controller
times and compares its setpoints with the recorded ones; it prints one summary line and
exits 0 when every value agrees within ``--tolerance`` (default 1e-6), 1 otherwise.

Exit codes: 0 done / shadow pass; 1 shadow mismatch; 2 bad arguments, bag or parameters
(the message names them); 3 interrupted (SIGINT/SIGTERM) before the end of the bag.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import List, Optional

from tps_shell.params import DOUBLE, STRING, ParamSpec, add_options, parse_options

EXIT_OK, EXIT_MISMATCH, EXIT_BAD_ARGS, EXIT_INTERRUPTED = 0, 1, 2, 3

OPTIONS = (
    ParamSpec("wait_for_subscribers", DOUBLE, "wait up to this many seconds until every topic has "
              "a subscriber", 0.0, 0.0, 3600.0),
    ParamSpec("namespace", STRING, "shadow: the controller's namespace", "/uav1"),
    ParamSpec("tolerance", DOUBLE, "shadow: largest accepted difference per setpoint value (N, "
              "rad/s, N m, rad)", 1e-6, 0.0, 1e6),
)


def parse_args(argv: List[str]):
    p = argparse.ArgumentParser(prog="bag_replay", description="Replay a rosbag2 bag (original "
                                "timing, --rate, --topics, --clock) or shadow-run the controller.")
    p.add_argument("bag", help="rosbag2 directory (MCAP or SQLite3)")
    p.add_argument("--rate", type=float, default=None,
                   help="time scale (2 = twice as fast; 0 = as fast as possible). Default 1, "
                        "or as fast as possible with --clock")
    p.add_argument("--topics", nargs="+", default=None, help="replay only these topics")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock from the recorded receive times")
    p.add_argument("--shadow", nargs="+", metavar="PARAMS.yaml", default=None,
                   help="shadow mode: tps_controller parameter file(s) of the controller to re-run")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="shadow: override a parameter (YAML value), e.g. --set k_theta=1.5")
    p.add_argument("--json", default=None, help="shadow: write the full result here")
    add_options(p, OPTIONS)
    args = p.parse_args(argv)
    for name, value in parse_options(p, args, OPTIONS).items():
        setattr(args, name, value)
    if args.rate is not None and not (args.rate >= 0.0 and args.rate < float("inf")):
        p.error(f"--rate {args.rate} must be >= 0 and finite")
    if args.rate is None:
        args.rate = 0.0 if args.clock else 1.0
    return args


def shadow_main(args) -> int:
    import yaml

    from tps_shell.params import ConfigError

    from tps_sim_bridge.bags.io import BagError
    from tps_sim_bridge.bags.shadow import ShadowError, run, yaml_parameters

    try:
        params = yaml_parameters(args.shadow, namespace=args.namespace)
        for item in args.set:
            name, sep, value = item.partition("=")
            if not sep or not name:
                raise ShadowError(f"--set {item!r}: expected NAME=VALUE")
            params[name] = yaml.safe_load(value)
        result = run(args.bag, params, args.namespace, args.tolerance)
    except (BagError, ShadowError, ConfigError, OSError) as err:
        print(f"bag_replay: shadow: {err}", file=sys.stderr, flush=True)
        return EXIT_BAD_ARGS
    for w in result.warnings:
        print(f"bag_replay: shadow warning: {w}", file=sys.stderr, flush=True)
    for s in result.segments:
        extra = f" SKIPPED: {s.skipped}" if s.skipped else ""
        print(f"shadow segment {s.mode}: rows={s.rows} compared={s.compared} "
              f"t=[{s.t_first:.3f}, {s.t_last:.3f}] max_error={s.max_error:.3g} "
              f"ref_error={s.ref_error:.3g}{extra}", flush=True)
    print(result.summary(), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result.as_dict(), f, indent=2)
    return EXIT_OK if result.passed else EXIT_MISMATCH


def replay_main(args, argv) -> int:
    import rclpy
    from rclpy.node import Node
    from tps_shell import qos, stamps
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from tps_sim_bridge.bags import io
    from tps_shell.runtime import StopSignals

    from tps_sim_bridge.bags.ros_shell import message_class, publisher_qos

    try:
        reader = io.open_reader(args.bag)
        conns = {c.topic: c for c in reader.connections}
        reader.close()
        wanted = set(conns) if args.topics is None else set(args.topics)
        missing = wanted - set(conns)
        if missing:
            raise io.BagError(f"{args.bag}: no topic {sorted(missing)} in the bag (it has "
                              f"{sorted(conns)})")
        if args.clock:
            wanted.discard("/clock")
        classes = {t: message_class(conns[t].msgtype) for t in wanted}
    except io.BagError as err:
        print(f"bag_replay: {err}", file=sys.stderr, flush=True)
        return EXIT_BAD_ARGS

    stop = StopSignals()
    stop.install()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bag_replay")
    try:
        pubs = {t: node.create_publisher(classes[t], t,
                                         publisher_qos(list(conns[t].ext.offered_qos_profiles)))
                for t in sorted(wanted)}
        # reliable: a replay's /clock drives use_sim_time readers that must see every step
        clock_pub = node.create_publisher(Clock, "/clock", qos.reliable(10)) if args.clock else None
        every = list(pubs.values()) + ([clock_pub] if clock_pub else [])
        deadline = time.monotonic() + args.wait_for_subscribers
        while (time.monotonic() < deadline and stop.count == 0
               and not all(p.get_subscription_count() > 0 for p in every)):
            time.sleep(0.05)
        print(f"bag_replay: replaying {len(pubs)} topics from {args.bag} at "
              f"{'full speed' if args.rate == 0 else f'rate {args.rate:g}'}"
              f"{' with /clock' if clock_pub else ''}", flush=True)
        sent, clocks, log0, wall0, last_clock = 0, 0, None, None, None
        for rec in io.read(args.bag, only=sorted(wanted)):
            if stop.count:
                break
            if log0 is None:
                log0, wall0 = rec.log_ns, time.monotonic()
            if args.rate > 0.0:
                target = wall0 + (rec.log_ns - log0) * 1e-9 / args.rate
                while stop.count == 0:
                    wait = target - time.monotonic()
                    if wait <= 0.0:
                        break
                    time.sleep(min(wait, 0.05))
            if clock_pub is not None and (last_clock is None or rec.log_ns > last_clock):
                last_clock = rec.log_ns
                msg = Clock()
                stamps.fill(msg.clock, rec.log_ns)
                clock_pub.publish(msg)
                clocks += 1
            pubs[rec.topic].publish(rec.data)
            sent += 1
        span = 0.0 if wall0 is None else time.monotonic() - wall0
        print(f"bag_replay summary: published={sent} clock={clocks} wall_s={span:.3f}"
              f"{' INTERRUPTED' if stop.count else ''}", flush=True)
        # reliable writers keep the last samples until their readers acknowledge them: a
        # full-speed replay that exits at once lost 7 of 8 /clock messages on a busy machine
        from rclpy.duration import Duration
        unacked = [p.topic_name for p in every if not p.wait_for_all_acked(Duration(seconds=2.0))]
        if unacked:
            print(f"bag_replay: not acknowledged within 2 s by every reader: {unacked}", flush=True)
        return EXIT_INTERRUPTED if stop.count else EXIT_OK
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        stop.restore()


def main(argv: Optional[List[str]] = None) -> int:
    """Console script ``bag_replay``."""
    from rclpy.utilities import remove_ros_args
    argv = sys.argv if argv is None else ["bag_replay", *argv]
    args = parse_args(remove_ros_args(argv)[1:])
    if args.shadow is not None:
        return shadow_main(args)
    return replay_main(args, argv)


if __name__ == "__main__":
    sys.exit(main())
