"""Split a py-spy raw profile (``py-spy record -f raw``) of a node into where its time goes:
executor, taking/deserializing messages, our code, building/serializing/publishing, timers and
the rest. Each sample goes to the first category (from the innermost frame out) that matches.
Run on a node at 200 Hz, e.g. while bench/bench_node_cpu.py drives it:

    py-spy record -p PID -d 10 -r 200 -f raw -o node.txt
    .venv/bin/python bench/profile_breakdown.py node.txt [more.txt ...]

Printed (shares of the process's sampled, non-idle time), never asserted.
"""
from __future__ import annotations

import sys
from collections import Counter

# (category, substrings of a frame), tried innermost frame first
RULES = (
    ("publish", ("publisher.py", "cdr.py:8", "cdr.py:9", "cdr.py:10", "cdr.py:11", "Encoder.encode",
                 "_pack", "msg/_", "__init__ (geometry_msgs", "__init__ (nav_msgs", "__init__ (std_msgs")),
    ("take + deserialize", ("_take_subscription", "decode_", "convert_to_py", "_rclpy_pybind11")),
    ("executor", ("executors.py", "callback_groups.py", "task.py", "waitable.py", "event_handler.py",
                  "spin_until_signalled", "spin_once", "contextlib.py", "guard_condition.py",
                  "timer.py", "clock.py", "node.py")),
    ("our code", ("tps_control/", "tps_sim_bridge/")),
)


def categorize(path: str) -> Counter:
    c = Counter()
    for line in open(path):
        line = line.rstrip()
        if not line:
            continue
        stack, n = line.rsplit(" ", 1)
        frames = stack.split(";")
        for frame in reversed(frames):
            cat = next((name for name, keys in RULES if any(k in frame for k in keys)), None)
            if cat is not None:
                c[cat] += int(n)
                break
        else:
            c["other"] += int(n)
    return c


def main(paths) -> None:
    for p in paths:
        c = categorize(p)
        total = sum(c.values())
        print(f"{p}: {total} samples: " + ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in c.most_common()))


if __name__ == "__main__":
    main(sys.argv[1:])
