"""The process shell every tps_lab node shares: rclpy start-up, signals, spin, shutdown.

Nodes install their own SIGINT/SIGTERM handlers (rclpy's would shut the context down
under a node that still has to publish a last message or write a summary), build the
node (a bad parameter is printed on stderr, logged as fatal and exits with
EXIT_BAD_PARAMETER), spin a SingleThreadedExecutor with spin_once so the loop can see
the signal (MultiThreadedExecutor loses messages at 200 Hz here), and tear down in order.
"""
from __future__ import annotations

import signal
import sys
from typing import Callable, Optional

EXIT_OK = 0
EXIT_BAD_PARAMETER = 2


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


def spin_until_signalled(node, executor, signals: StopSignals) -> int:
    while signals.count == 0:
        executor.spin_once(timeout_sec=0.05)
    return EXIT_OK


def run_node(name: str, make_node: Callable, bad_parameter: tuple, args: Optional[list] = None,
             body: Callable = spin_until_signalled, start_failures: Optional[dict] = None) -> int:
    """Run ``make_node()`` until SIGINT/SIGTERM (or until ``body(node, executor, signals)``
    returns an exit code); errors of the ``bad_parameter`` types exit 2 with their message,
    those of ``start_failures`` {error type: exit code} with theirs."""
    failures = {t: EXIT_BAD_PARAMETER for t in bad_parameter} | dict(start_failures or {})
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    signals = StopSignals()
    signals.install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        try:
            node = make_node()
        except tuple(failures) as err:
            print(f"{name}: {err}", file=sys.stderr, flush=True)
            rclpy.logging.get_logger(name).fatal(str(err))
            return next(code for t, code in failures.items() if isinstance(err, t))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        return body(node, executor, signals)
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        signals.restore()
