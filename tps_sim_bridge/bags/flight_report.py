"""``flight_report``: plots and metrics of a recorded flight (no ROS needed).

    flight_report BAG --out DIR [--settle-time S] [--b-true B [B ...]] [--sync-threshold RAD]
                  [--progress | --no-progress]

Writes DIR/summary.json, DIR/summary.md and the PNGs the bag supports (path_3d_*,
position_error_*, cable_angles_*, estimator_*, commands_*, events.png, sync_angles.png);
what the bag lacks is listed in both summaries and on stderr, never assumed. A progress
bar goes to stderr when it is a terminal (or with --progress). See
tps_sim_bridge.bags.summary for how each metric is defined.

Exit codes: 0 written; 2 bad arguments or a bag that cannot be read (the message says why).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import List, Optional

EXIT_OK, EXIT_BAD_ARGS = 0, 2


class Progress:
    """A one-line bar on a stream, redrawn at most 10 times a second."""

    def __init__(self, stream, width: int = 40):
        self.stream, self.width, self._last = stream, width, 0.0

    def __call__(self, done: int, total: int):
        now = time.monotonic()
        if done < total and now - self._last < 0.1:
            return
        self._last = now
        frac = 1.0 if total <= 0 else min(done / total, 1.0)
        n = int(frac * self.width)
        self.stream.write(f"\rreading bag [{'#' * n}{'.' * (self.width - n)}] {100 * frac:5.1f}% "
                          f"{done}/{total}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def parse_args(argv):
    p = argparse.ArgumentParser(prog="flight_report", description="Plots and metrics of a "
                                "recorded flight bag.")
    p.add_argument("bag", help="rosbag2 directory (MCAP or SQLite3)")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--settle-time", type=float, default=5.0,
                   help="metrics use TRACKING samples with trajectory time t >= this (s, default 5)")
    p.add_argument("--b-true", type=float, nargs="+", default=None,
                   help="true thrust disturbance (N; one value per b_hat column, or one for all)")
    p.add_argument("--sync-threshold", type=float, default=0.05,
                   help="agents are synchronized when every pair differs by less (rad, default 0.05)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="progress bar on stderr even when it is not a terminal")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    a = p.parse_args(argv)
    if not (a.settle_time >= 0.0 and a.settle_time < float("inf")):
        p.error(f"--settle-time {a.settle_time} must be >= 0 and finite")
    if not a.sync_threshold > 0.0:
        p.error(f"--sync-threshold {a.sync_threshold} must be > 0")
    return a


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from tps_sim_bridge.bags import extract, report, summary
    from tps_sim_bridge.bags.io import BagError

    show = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        fl = extract.load(args.bag, progress=Progress(sys.stderr) if show else None)
    except (BagError, OSError) as err:
        print(f"flight_report: {err}", file=sys.stderr, flush=True)
        return EXIT_BAD_ARGS
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s, arrays = summary.summarize(fl, args.settle_time, args.b_true, args.sync_threshold)
    written, skipped = report.write_all(fl, arrays, s, out)
    s["plots"] = [p.name for p in written]
    s["not_plotted"] = skipped
    (out / "summary.json").write_text(json.dumps(s, indent=2, sort_keys=False))
    md = summary.markdown(s)
    md += "\n## Plots\n\n" + "".join(f"* ![{p.stem}]({p.name})\n" for p in written)
    if skipped:
        md += "\n## Not plotted\n\n" + "".join(f"* {x}\n" for x in skipped)
    (out / "summary.md").write_text(md)
    for x in fl.lacks:
        print(f"flight_report: the bag lacks {x}", file=sys.stderr)
    print(f"flight_report: wrote {out / 'summary.json'}, {out / 'summary.md'} and "
          f"{len(written)} plots", flush=True)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
