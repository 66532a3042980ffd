"""The process shell every tps_lab node shares: rclpy start-up, signals, spin, shutdown.

Nodes install their own SIGINT/SIGTERM handlers (rclpy's would shut the context down
under a node that still has to publish a last message or write a summary), build the
node (a bad parameter -- tps_shell.params.ConfigError -- is printed on stderr, logged as
fatal and exits with EXIT_BAD_PARAMETER), spin, and tear down in order.

Executor: rclpy's experimental EventsExecutor (C++ event queue). Per callback it costs a
fraction of SingleThreadedExecutor, whose Python wait-set rebuild dominated every node's
profile at 200 Hz (docs/benchmarks.md); MultiThreadedExecutor loses messages at 200 Hz
here. The EventsExecutor exits cleanly only from a ``spin_once(timeout)`` loop, which is
what :func:`spin_until_signalled` is. It runs no coroutine callbacks and no guard
conditions: services that answer later use :func:`create_deferred_service`, and threaded
sources publish from their own thread. ``TPS_LAB_EXECUTOR=single`` selects
SingleThreadedExecutor instead (to compare the two in one run, or to rule the executor out).
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
from typing import Callable, Optional

from tps_shell.params import ConfigError

EXIT_OK = 0
EXIT_BAD_PARAMETER = 2
EXECUTOR_ENV = "TPS_LAB_EXECUTOR"
EXECUTORS = ("events", "single")
SPIN_TIMEOUT_S = 0.05   # the longest a stop signal waits for the spin loop to look


class StopSignals:
    """SIGINT/SIGTERM -> a counter polled by the spin loop (no work in the handler)."""

    def __init__(self):
        self.count = 0
        self._old = {}

    def _handler(self, signum, frame):
        self.count += 1

    def install(self) -> None:
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handler)

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def executor_kind() -> str:
    kind = os.environ.get(EXECUTOR_ENV, "events") or "events"
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(context=None):
    """The executor every node spins on (see the module docstring)."""
    if executor_kind() == "single":
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def spin_until_signalled(node, executor, signals: StopSignals) -> int:
    while signals.count == 0:
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    return EXIT_OK


class LogThrottle:
    """At most one line per ``period_s`` (wall clock) per key. rclpy's own
    ``throttle_duration_sec`` inspects the caller's stack on every call (~0.5 ms here) even
    when it then drops the line: at 200 Hz of bad input that alone is a core's tenth."""

    def __init__(self, period_s: float = 1.0):
        self.period_s = period_s
        self._last: dict = {}

    def __call__(self, key="") -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) < self.period_s:
            return False
        self._last[key] = now
        return True


class _Pending:
    """What a deferred service callback returns: the executor hands it to send_response
    together with the request header, which is kept until the answer is known."""

    __slots__ = ("header", "response")

    def __init__(self):
        self.header = self.response = None


def create_deferred_service(node, srv_type, name: str, start: Callable, **kwargs):
    """A service that answers after its callback has returned (e.g. after a COMMAND_ACK).

    ``start(request, reply)`` begins the work; ``reply(response)`` sends the answer, once,
    now or later, from any callback of the node. Both executors call
    ``service.send_response(response, header)`` with what the callback returned; the
    wrapper below keeps the header of a pending request instead of sending, which is how
    the answer can wait without a coroutine (the EventsExecutor runs none).
    """
    srv = None

    def callback(request, response):
        pending = _Pending()

        def reply(resp):
            if pending.response is not None:
                raise RuntimeError(f"{name}: answered twice")
            pending.response = resp
            if pending.header is not None:
                send(resp, pending.header)

        start(request, reply)
        return pending

    srv = node.create_service(srv_type, name, callback, **kwargs)
    send = srv.send_response

    def send_response(response, header):
        if isinstance(response, _Pending):
            response.header = header
            if response.response is not None:       # answered within the callback
                send(response.response, header)
            return
        send(response, header)

    srv.send_response = send_response
    return srv


def run_node(name: str, make_node: Callable, args: Optional[list] = None,
             body: Callable = spin_until_signalled, start_failures: Optional[dict] = None) -> int:
    """Run ``make_node()`` until SIGINT/SIGTERM (or until ``body(node, executor, signals)``
    returns an exit code). A tps_shell.params.ConfigError while building the node exits
    EXIT_BAD_PARAMETER (2) with its message; errors of ``start_failures`` {error type:
    exit code} exit with theirs."""
    return run_nodes(name, [make_node], args,
                     (lambda nodes, ex, sig: body(nodes[0], ex, sig)), start_failures)


def run_nodes(name: str, makers: list, args: Optional[list] = None,
              body: Optional[Callable] = None, start_failures: Optional[dict] = None) -> int:
    """Several nodes in one process on one executor (composition); see :func:`run_node`.
    ``body(nodes, executor, signals)`` defaults to spinning until a stop signal."""
    failures = {ConfigError: EXIT_BAD_PARAMETER} | dict(start_failures or {})
    try:
        kind = executor_kind()
    except ValueError as err:
        print(f"{name}: {err}", file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    signals = StopSignals()
    signals.install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes, executor = [], None
    try:
        try:
            for make in makers:
                nodes.append(make())
        except tuple(failures) as err:
            print(f"{name}: {err}", file=sys.stderr, flush=True)
            rclpy.logging.get_logger(name).fatal(str(err))
            return next(code for t, code in failures.items() if isinstance(err, t))
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        if len(nodes) > 1 or kind != "events":
            nodes[0].get_logger().info(f"executor {kind}, {len(nodes)} node(s) in this process")
        if body is None:
            return spin_until_signalled(nodes, executor, signals)
        return body(nodes, executor, signals)
    finally:
        if executor is not None:
            executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        signals.restore()
