"""Waiting in tests: the one ``spin_until`` (an executor) and ``poll_until`` (no ROS)."""
from __future__ import annotations

import time
from typing import Callable


def spin_until(executor, pred: Callable[[], bool], timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``pred()`` holds or ``timeout`` (wall s) passes; pred's last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        executor.spin_once(timeout_sec=step)
    return pred()


def spin_for(executor, seconds: float, step: float = 0.01) -> None:
    """Spin ``executor`` for ``seconds`` of wall time."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=step)


def poll_until(pred: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    """Sleep-poll ``pred()`` (state another thread or process updates) until it holds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()
