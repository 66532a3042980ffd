"""``tps_ping``: round-trip check of a ROS 2 stack and its DDS discovery.

A lab runs one ``tps_ping`` with ``role:=pong`` on one machine (or process) and one with
``role:=ping`` on another. The ping side publishes ``count`` messages at ``rate_hz`` on
``<topic_prefix>/ping``; the pong side echoes every message unchanged on
``<topic_prefix>/pong``; the ping side matches the echoes by sequence number, measures
round-trip times with its own monotonic clock, prints one summary line and exits::

    tps_ping summary: sent=20 received=20 lost=0 rtt_median_ms=0.412 rtt_p99_ms=1.020

Message: ``geometry_msgs/msg/PointStamped``, re-purposed (see docs/interfaces.md):

* ``header.stamp``    -- ping's node clock at sending (honours ``use_sim_time``); for a
  human looking at the topic only, the RTT does not use it;
* ``header.frame_id`` -- the ``payload`` parameter (lets a lab test larger messages); pong
  echoes it and ping counts an echo with a different payload as corrupt, not received;
* ``point.x``         -- the sequence number 0, 1, 2, ... (a float64, exact below 2**53);
* ``point.y``, ``point.z`` -- 0.

QoS on both topics: reliable, volatile, keep-last 10.

Exit codes (ping): 0 every ping came back; 1 some lost or corrupt; 2 invalid parameter;
3 no pong was discovered within ``discovery_timeout_s``. Pong runs until SIGINT/SIGTERM and
then exits 0. A first SIGINT/SIGTERM on ping stops sending and waits up to
``reply_timeout_s`` for outstanding echoes (a second one exits at once), then prints the
summary as usual.

Nothing here computes with rclpy objects except the node class: the statistics are the pure
functions :func:`percentile`, :func:`summarize` and :func:`format_summary`.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

from tps_shell.params import DOUBLE, INT, STRING, ConfigError, ParamSpec
from tps_shell.runtime import EXIT_BAD_PARAMETER, EXIT_OK, StopSignals, run_node  # noqa: F401

NODE_NAME = 'tps_ping'
ROLES = ('ping', 'pong')

EXIT_LOST = 1
EXIT_NO_DISCOVERY = 3


# --------------------------------------------------------------------------------------
# functional core
# --------------------------------------------------------------------------------------

def percentile(values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile ``q`` in [0, 100] of ``values`` (nan when empty).

    Nearest rank: the smallest value such that at least q % of the data are <= it, so the
    p99 of fewer than 100 samples is their maximum. Never interpolates.
    """
    if not 0.0 <= q <= 100.0:
        raise ValueError(f'percentile q must be in [0, 100], got {q}')
    if not values:
        return math.nan
    ordered = sorted(values)
    rank = max(1, math.ceil(q / 100.0 * len(ordered)))
    return ordered[rank - 1]


@dataclass(frozen=True)
class PingSummary:
    """Outcome of one ping run; times in milliseconds."""

    sent: int
    received: int
    lost: int
    corrupt: int
    unexpected: int
    rtt_median_ms: float
    rtt_p99_ms: float
    rtt_max_ms: float

    @property
    def ok(self) -> bool:
        """True when every ping came back intact."""
        return self.sent > 0 and self.received == self.sent


def summarize(sent: int, rtts_s: Sequence[float], corrupt: int = 0,
              unexpected: int = 0) -> PingSummary:
    """Summary of a run: ``sent`` pings, ``rtts_s`` round-trip times (s) of the intact echoes.

    ``corrupt`` echoes (wrong payload) count as lost; ``unexpected`` echoes (unknown or
    repeated sequence numbers) are reported and count for nothing else.
    """
    if sent < 0 or corrupt < 0 or unexpected < 0:
        raise ValueError('counts must be non-negative')
    received = len(rtts_s)
    if received > sent:
        raise ValueError(f'received {received} > sent {sent}')
    ms = [1000.0 * r for r in rtts_s]
    return PingSummary(
        sent=sent,
        received=received,
        lost=sent - received,
        corrupt=corrupt,
        unexpected=unexpected,
        rtt_median_ms=statistics.median(ms) if ms else math.nan,
        rtt_p99_ms=percentile(ms, 99.0),
        rtt_max_ms=max(ms) if ms else math.nan,
    )


def format_summary(s: PingSummary) -> str:
    """The one summary line, ``key=value`` fields, parsed by tests and lab scripts."""
    return (f'{NODE_NAME} summary: sent={s.sent} received={s.received} lost={s.lost} '
            f'corrupt={s.corrupt} unexpected={s.unexpected} '
            f'rtt_median_ms={s.rtt_median_ms:.3f} rtt_p99_ms={s.rtt_p99_ms:.3f} '
            f'rtt_max_ms={s.rtt_max_ms:.3f}')


def parse_summary(line: str) -> Dict[str, float]:
    """Inverse of :func:`format_summary` (for tests and scripts): field name -> number."""
    prefix = f'{NODE_NAME} summary:'
    idx = line.find(prefix)
    if idx < 0:
        raise ValueError(f'not a {NODE_NAME} summary line: {line!r}')
    out: Dict[str, float] = {}
    for field in line[idx + len(prefix):].split():
        key, _, value = field.partition('=')
        out[key] = float(value)
    return out


def topic_names(prefix: str) -> tuple:
    """(ping topic, pong topic) for ``topic_prefix``; '' gives node-relative 'ping'/'pong'."""
    prefix = prefix.rstrip('/')
    if not prefix:
        return 'ping', 'pong'
    return f'{prefix}/ping', f'{prefix}/pong'


# --------------------------------------------------------------------------------------
# imperative shell
# --------------------------------------------------------------------------------------

SPECS = (
    ParamSpec('role', STRING, "'ping' sends and measures, 'pong' echoes", 'ping', choices=ROLES),
    ParamSpec('topic_prefix', STRING, "prefix of the topics <prefix>/ping and <prefix>/pong; '' = "
              "node-relative 'ping'/'pong', so '-r __ns:=/uav1' gives /uav1/ping", ''),
    ParamSpec('rate_hz', DOUBLE, 'pings per second (ping role)', 10.0, 0.0, 1000.0, lo_open=True),
    ParamSpec('count', INT, 'number of pings before exiting, 0 = until SIGINT/SIGTERM', 10, 0,
              10_000_000),
    ParamSpec('payload', STRING, 'string carried in header.frame_id and echoed back (at most '
              '65000 characters)', 'tps_lab'),
    ParamSpec('discovery_timeout_s', DOUBLE, 'ping gives up (exit 3) if no pong is matched within '
              'this time (s)', 10.0, 0.0, 3600.0, lo_open=True),
    ParamSpec('reply_timeout_s', DOUBLE, 'after the last ping, wait this long (s) for outstanding '
              'echoes', 2.0, 0.0, 3600.0),
)


def make_node_class():
    """Build the node class (deferred so that importing this module needs no rclpy)."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.node import Node
    from rclpy.validate_full_topic_name import validate_full_topic_name

    from tps_shell import qos as qos_profiles
    from tps_shell.ros_params import load

    qos = qos_profiles.reliable(10)

    class PingNode(Node):
        """Ping or pong side of the round-trip check; see the module docstring."""

        def __init__(self):
            super().__init__(NODE_NAME)
            self._load_parameters()
            ping_topic, pong_topic = topic_names(self.topic_prefix)
            full_names = []
            for t in (ping_topic, pong_topic):
                try:
                    full = expand_topic_name(t, self.get_name(), self.get_namespace())
                    validate_full_topic_name(full)
                except Exception as e:  # ValueError, InvalidTopicNameException
                    raise ConfigError('topic_prefix',
                                       f'{self.topic_prefix!r} gives no valid topic name '
                                       f'({t!r}): {e}') from None
                full_names.append(full)
            self.ping_topic, self.pong_topic = full_names
            self.echoed = 0
            self.sent = 0
            self.corrupt = 0
            self.unexpected = 0
            self.rtts: List[float] = []
            self._outstanding: Dict[int, float] = {}
            if self.role == 'pong':
                self._pub = self.create_publisher(PointStamped, pong_topic, qos)
                self._sub = self.create_subscription(PointStamped, ping_topic,
                                                     self._on_ping, qos)
            else:
                self._pub = self.create_publisher(PointStamped, ping_topic, qos)
                self._sub = self.create_subscription(PointStamped, pong_topic,
                                                     self._on_pong, qos)
            self.get_logger().info(
                f'role={self.role} ping={self.ping_topic} pong={self.pong_topic} '
                f'rate_hz={self.rate_hz} count={self.count} payload={self.payload!r}')

        # -- parameters ---------------------------------------------------------------
        def _load_parameters(self):
            v = load(self, SPECS)
            for name in ('role', 'topic_prefix', 'rate_hz', 'count', 'payload',
                         'discovery_timeout_s', 'reply_timeout_s'):
                setattr(self, name, v[name])
            if len(self.payload) > 65000:
                raise ConfigError('payload', f'{len(self.payload)} characters > 65000')

        # -- callbacks ----------------------------------------------------------------
        def _on_ping(self, msg):
            self._pub.publish(msg)
            self.echoed += 1

        def _on_pong(self, msg):
            now = time.monotonic()
            seq = int(msg.point.x)
            t0 = self._outstanding.pop(seq, None)
            if t0 is None:
                self.unexpected += 1
            elif msg.header.frame_id != self.payload:
                self.corrupt += 1
            else:
                self.rtts.append(now - t0)

        # -- ping side ----------------------------------------------------------------
        def matched(self) -> bool:
            """True once a pong subscribes to our pings and publishes to our subscription."""
            return (self._pub.get_subscription_count() > 0
                    and self._sub.get_publisher_count() > 0)

        def send_one(self):
            msg = PointStamped()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.payload
            msg.point.x = float(self.sent)
            self._outstanding[self.sent] = time.monotonic()
            self._pub.publish(msg)
            self.sent += 1

        @property
        def outstanding(self) -> int:
            return len(self._outstanding)

    return PingNode, rclpy


def _run_pong(node, executor, sig: StopSignals) -> int:
    while sig.count == 0:
        executor.spin_once(timeout_sec=0.05)
    node.get_logger().info(f'pong: echoed {node.echoed} message(s), stopping')
    print(f'{NODE_NAME} pong: echoed={node.echoed}', flush=True)
    return EXIT_OK


def _run_ping(node, executor, sig: StopSignals) -> int:
    log = node.get_logger()
    deadline = time.monotonic() + node.discovery_timeout_s
    while not node.matched():
        if sig.count:
            log.info('interrupted before a pong was matched')
            print(format_summary(summarize(0, [])), flush=True)
            return EXIT_NO_DISCOVERY
        if time.monotonic() > deadline:
            msg = (f'no pong matched on {node.ping_topic} / {node.pong_topic} within '
                   f'{node.discovery_timeout_s} s: check that a tps_ping role:=pong runs '
                   'with the same ROS_DOMAIN_ID, namespace and topic_prefix, and that '
                   'ROS_AUTOMATIC_DISCOVERY_RANGE (or the discovery server) lets them meet')
            log.error(msg)
            print(f'{NODE_NAME}: {msg}', file=sys.stderr, flush=True)
            print(format_summary(summarize(0, [])), flush=True)
            return EXIT_NO_DISCOVERY
        executor.spin_once(timeout_sec=0.05)
    log.info('pong matched, sending')

    period = 1.0 / node.rate_hz
    next_send = time.monotonic()
    while sig.count == 0 and (node.count == 0 or node.sent < node.count):
        now = time.monotonic()
        if now >= next_send:
            node.send_one()
            next_send += period
            if next_send < now:          # fell behind (slow machine): do not burst
                next_send = now + period
        executor.spin_once(timeout_sec=max(0.0, min(next_send - time.monotonic(), 0.05)))

    seen = sig.count
    deadline = time.monotonic() + node.reply_timeout_s
    while node.outstanding and time.monotonic() < deadline and sig.count <= seen:
        executor.spin_once(timeout_sec=0.05)

    s = summarize(node.sent, node.rtts, node.corrupt, node.unexpected)
    line = format_summary(s)
    (log.info if s.ok else log.error)(line)
    print(line, flush=True)
    return EXIT_OK if s.ok else EXIT_LOST


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``tps_ping``; accepts the usual ``--ros-args ...``."""
    PingNode, _ = make_node_class()

    def body(node, executor, sig):
        return (_run_pong if node.role == 'pong' else _run_ping)(node, executor, sig)

    return run_node(NODE_NAME, PingNode, args, body)


if __name__ == '__main__':
    sys.exit(main())
