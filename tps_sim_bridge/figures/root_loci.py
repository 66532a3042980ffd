"""Root loci of Figs 2.13 and 2.14, generated from tps_control.delay_analysis.

    python -m tps_sim_bridge.figures.root_loci --out out/root_loci

k_theta is the law's (2.5.11) gain; the thesis's figures use the sign of (2.5.17) as
printed, i.e. -k_theta (see tps_control.saturated_load). Constants of 2.5.7.
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

from tps_control.delay_analysis import char_poly

from tps_sim_bridge.figures.load_experiments import PARAMS

K_P, K_V = 3.5, 5.5


def _locus(ax, polys, values, label):
    import matplotlib.pyplot as plt

    colours = plt.cm.viridis(np.linspace(0, 1, len(values)))
    for coeffs, c in zip(polys, colours):
        roots = np.roots(coeffs)
        roots = roots[roots.imag >= -1e-12]  # conjugates omitted, as in the thesis
        ax.plot(roots.real, roots.imag, ".", color=c, ms=3)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set(xlabel="Re (1/s)", ylabel="Im (1/s)", title=label)
    ax.grid(True, alpha=0.3)
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(values[0], values[-1]))
    return sm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Root loci of Figs 2.13 and 2.14")
    ap.add_argument("--out", default="out/root_loci")
    out = pathlib.Path(ap.parse_args(argv).out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # Fig 2.13: no delay, k_theta from 0 down to -10 (thesis: its k_theta from 0 to 10)
    kth = np.linspace(0.0, -10.0, 201)
    fig, ax = plt.subplots(figsize=(7, 5))
    sm = _locus(ax, [char_poly(PARAMS, K_P, K_V, k) for k in kth], kth, "Fig 2.13: roots of A_x, k_theta in [-10, 0]")
    fig.colorbar(sm, ax=ax, label="law k_theta (s^-2)")
    fig.savefig(out / "fig_2_13_root_locus_k_theta.png", dpi=110)
    # Fig 2.14a: several delays, k_theta sweeping
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    kth = np.linspace(-37.0, 40.0, 300)
    for ax, tc in zip(axes, (0.2, 0.6, 1.0)):
        sm = _locus(ax, [char_poly(PARAMS, K_P, K_V, k, 1.0 / tc) for k in kth], kth,
                    f"Fig 2.14a: 1/k_theta_bar = {tc} s")
    fig.colorbar(sm, ax=axes, label="law k_theta (s^-2)")
    fig.savefig(out / "fig_2_14a_delay_k_theta.png", dpi=110)
    # Fig 2.14b: several k_theta, k_theta_bar sweeping
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    kb = np.geomspace(0.1, 10.0, 300)
    for ax, k in zip(axes, (1.5, 0.0, -2.0)):
        sm = _locus(ax, [char_poly(PARAMS, K_P, K_V, k, b) for b in kb], kb, f"Fig 2.14b: law k_theta = {k} s^-2")
    fig.colorbar(sm, ax=axes, label="k_theta_bar (1/s)")
    fig.savefig(out / "fig_2_14b_delay_k_theta_bar.png", dpi=110)
    print(f"root loci written to {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
