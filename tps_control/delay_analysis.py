"""Stability of the saturated law under attitude-loop delay, thesis 2.5.5-2.5.6.

Horizontal axis h of the load at hover, linearised (slopes of sat(.) are 1 at 0):
without delay the load position obeys the chain of four integrators A_h (2.5.17); with
the attitude inner loop (2.5.26), r' = k_theta_bar Pi(r) u/|u|, the horizontal force is a
first-order lag of the commanded one and the chain has five integrators, Abar_h (2.5.32).
With c = (g/L)(M+m)/M and this module's k_theta the law's (2.5.11) (see saturated_load for
the sign):

    no delay:  s^4 + k_v s^3 + (c + k_p - k_theta) s^2 + (g/L) k_v s + (g/L) k_p
    delay:     s^5 + kb s^4 + (c + kb k_v) s^3 + kb (c + k_p - k_theta) s^2 + kb k_v (g/L) s + kb k_p (g/L)

(kb = k_theta_bar), derived in ``test_core_saturated_load`` from the plant. Routh's first
column of the second, for k_theta = 0, is proportional to (2.5.35): its third entry has the
sign of gamma = kb k_v - k_p, whence Theorem 2.5.3: stable iff kb > k_p/k_v; in general
kb > (k_p - k_theta)/k_v is necessary (2.5.37), and the other entries decide sufficiency.
"""
from __future__ import annotations

import numpy as np

from tps_control.saturated_load import SaturatedGains
from tps_control.slung_load import SlungLoadParams


def _c(params: SlungLoadParams) -> float:
    return params.gravity / params.L * (params.M + params.m) / params.M


def A_h(params: SlungLoadParams, k_p: float, k_v: float, k_theta: float) -> np.ndarray:
    """(2.5.17) in the chain coordinates (p, p', p'', p'''), law's k_theta."""
    gl = params.gravity / params.L
    A = np.diag(np.ones(3), 1)
    A[3] = (-gl * k_p, -gl * k_v, -(k_p - k_theta + _c(params)), -k_v)
    return A


def A_bar_h(params: SlungLoadParams, k_p: float, k_v: float, k_theta: float, k_theta_bar: float) -> np.ndarray:
    """(2.5.32): five integrators, the fifth state is p'''' (the thesis scales it as
    (g^2/L)((M+m)/M)(theta - theta_bar)); last row k_theta_bar e4^T A_h - c e4^T, -k_theta_bar."""
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 2] = A[2, 3] = A[3, 4] = 1.0
    A[4, :4] = k_theta_bar * A_h(params, k_p, k_v, k_theta)[3]
    A[4, 3] -= _c(params)
    A[4, 4] = -k_theta_bar
    return A


def char_poly(params: SlungLoadParams, k_p: float, k_v: float, k_theta: float,
              k_theta_bar: float | None = None) -> np.ndarray:
    """Characteristic polynomial coefficients, highest power first (module docstring)."""
    gl, c = params.gravity / params.L, _c(params)
    a = np.array((1.0, k_v, c + k_p - k_theta, gl * k_v, gl * k_p))
    if k_theta_bar is None:
        return a
    kb = k_theta_bar
    return np.array((1.0, kb, c + kb * k_v, kb * (c + k_p - k_theta), kb * k_v * gl, kb * k_p * gl))


def routh_first_column(coeffs) -> np.ndarray:
    """First column of Routh's array of a polynomial (highest power first).

    A zero that would need an epsilon substitution is returned as 0 (the polynomial is
    then not Hurwitz), so callers test ``all(col > 0)``.
    """
    a = [float(x) for x in coeffs]
    n = len(a)
    rows = [a[0::2], a[1::2]]
    width = len(rows[0])
    rows = [r + [0.0] * (width - len(r)) for r in rows]
    for _ in range(n - 2):
        r1, r2 = rows[-2], rows[-1]
        if r2[0] == 0.0:
            rows.append([0.0] * width)
            break
        rows.append([(r2[0] * r1[j + 1] - r1[0] * r2[j + 1]) / r2[0] for j in range(width - 1)] + [0.0])
    return np.array([r[0] for r in rows[:n]])


def axis_is_stable(params: SlungLoadParams, k_p: float, k_v: float, k_theta: float,
                   k_theta_bar: float | None) -> bool:
    return bool(np.all(routh_first_column(char_poly(params, k_p, k_v, k_theta, k_theta_bar)) > 0.0))


def is_exponentially_stable(params: SlungLoadParams, gains: SaturatedGains,
                            k_theta_bar: float | None = None) -> bool:
    """Is hover exponentially stable with attitude-loop gain k_theta_bar (None: no delay)?

    Vertical axis: k_p,z, k_v,z > 0 (a chain of two integrators, A_z of (2.5.17)); the
    integral action is left out of the linear analysis, as in the thesis.
    """
    horizontal = all(
        axis_is_stable(params, gains.k_p[h], gains.k_v[h], gains.k_theta, k_theta_bar) for h in (0, 1)
    )
    return horizontal and gains.k_p[2] > 0 and gains.k_v[2] > 0


def min_k_theta_bar(params: SlungLoadParams, gains: SaturatedGains, upper: float = 1e3,
                    tol: float = 1e-9) -> float:
    """Smallest k_theta_bar (1/s) above which hover stays exponentially stable up to ``upper``.

    Starts from the necessary bound (2.5.37), max_h (k_p,h - k_theta)/k_v,h, and bisects on
    Routh's criterion; raises ValueError when the gains are unstable even at ``upper``
    (e.g. k_theta too large: the no-delay loop itself is unstable).
    """
    if not is_exponentially_stable(params, gains, upper):
        raise ValueError(f"unstable even for k_theta_bar = {upper}: no attitude loop is fast enough")
    lo = max(0.0, max((gains.k_p[h] - gains.k_theta) / gains.k_v[h] for h in (0, 1)))
    if is_exponentially_stable(params, gains, lo + tol):
        return lo
    hi = upper
    while hi - lo > tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        if is_exponentially_stable(params, gains, mid):
            hi = mid
        else:
            lo = mid
    return hi


def max_real_part(A: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(A).real))


def necessary_bound(gains: SaturatedGains) -> float:
    """(2.5.37): k_theta_bar > (k_p,h - k_theta)/k_v,h for h = x, y (law's k_theta)."""
    return max((gains.k_p[h] - gains.k_theta) / gains.k_v[h] for h in (0, 1))

