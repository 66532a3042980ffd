"""Bounded control of the double integrator, thesis Section 2.2.5, (2.2.50)-(2.2.56).

Per axis (p, v) the law (2.2.53) is

    u(p, v) = -rho(Omega(v) + sigma(p))
              - k (v + sigma(p)) / (Omega(v) + sigma(p)) * sigma(p) / Omega'(v)
              - sigma'(p) v / Omega'(v),

with Lyapunov function (2.2.54) V = k int_0^p sigma + (Omega(v) + sigma(p))^2 / 2 and
W = -dV f (2.2.55) = k sigma(p)^2 + Omega'(v) (Omega(v) + sigma(p)) rho(Omega(v) + sigma(p))
(2.2.56). The extraction of (2.2.53) garbles the fraction; the reading above is the
unique u that makes dV (v, u) = -W, which ``test_core_double_integrator`` checks.

The ratio r = (v + sigma)/(Omega(v) + sigma) is identically 1 where Omega(v) = v
(|v| <= width), including at v = -sigma(p) where the quotient is 0/0: it is
evaluated as 1 there, and as the quotient outside, where Omega(v) + sigma != 0
because |Omega(v)| > |v| > width >= bar(sigma).

Any object with ``jet(p, v) -> DoubleIntegratorJet`` and ``u_inf`` can stand in for
this class in ``TPSController`` (Remark 2.2.5: the TPS law is a function of the
double-integrator law).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tps_control.errors import positive
from tps_control.saturations import OmegaPolynomial, SigmoidSaturation


@dataclass(frozen=True)
class DoubleIntegratorJet:
    """u and dV/dv with the partial derivatives the TPS law needs, per axis.

    The law is decoupled per axis, so every Jacobian/Hessian is diagonal and is
    stored as its diagonal (3-tuples of floats): u_p = du_i/dp_i, u_pv = d2u_i/dp_i dv_i ...
    ``q`` is the gradient of V_di in v, dV/dv_i = (Omega(v_i) + sigma(p_i)) Omega'(v_i).
    """

    u: tuple
    u_p: tuple
    u_v: tuple
    u_pp: tuple
    u_pv: tuple
    u_vv: tuple
    q: tuple
    q_p: tuple
    q_v: tuple
    V: float  # V_xi (2.2.54), summed over axes
    W: float  # W_xi (2.2.56), summed over axes


class BoundedDoubleIntegrator:
    """The bounded law (2.2.53) on each axis of an n-dimensional double integrator.

    Defaults are Example 2.2.1: sigma(s) = 0.25 s/sqrt(1+s^2), rho(s) = 0.70 s/sqrt(1+s^2),
    k = 1, Omega of Example 2.2.1 (linear on [-1, 1]). ``u_inf`` (m/s^2 for the TPS) bounds
    |u_i| on every axis: rho_bar + k sigma_bar + sigma'_bar M, M = sup |v / Omega'(v)|.
    """

    def __init__(
        self,
        sigma: SigmoidSaturation | None = None,
        rho: SigmoidSaturation | None = None,
        k: float = 1.0,
        omega: OmegaPolynomial | None = None,
    ):
        self.sigma = sigma if sigma is not None else SigmoidSaturation(0.25)
        self.rho = rho if rho is not None else SigmoidSaturation(0.70)
        self.omega = omega if omega is not None else OmegaPolynomial(1.0)
        k = float(k)
        if not math.isfinite(k) or k <= 0.0:
            raise ValueError(f"k must be a finite positive number, got {k!r}")
        self.k = k
        if self.sigma.bar > self.omega.width:
            raise ValueError(
                f"sigma.bar = {self.sigma.bar} exceeds omega.width = {self.omega.width}: "
                "(2.2.53) needs Omega(v) = v on [-sigma_bar, sigma_bar]"
            )
        self.u_inf = (
            self.rho.bar + self.k * self.sigma.bar
            + self.sigma.slope_max * self.omega.v_over_slope_max
        )

    @classmethod
    def scaled_to(cls, u_inf: float, k: float = 1.0) -> "BoundedDoubleIntegrator":
        """Example 2.2.1's sigma and rho scaled by one factor so that the bound is u_inf."""
        ref = cls(k=k)
        f = float(u_inf) / ref.u_inf
        return cls(SigmoidSaturation(0.25 * f), SigmoidSaturation(0.70 * f), k)

    @classmethod
    def with_linear_gains(cls, k_p: float, k_d: float, sigma_bar: float = 0.5,
                          rho_bar: float = 3.0) -> "BoundedDoubleIntegrator":
        """The bounded law whose linearisation at the origin is u = -k_p p - k_d v (1/s^2, 1/s):
        to compare with (or replace) a linear PD law at equal small-error gains.

        Near 0, u = -rho'(0)(v + sigma'(0) p) - k sigma'(0) p - sigma'(0) v, so with slopes
        s = sigma'(0), rho_l = rho'(0): k_d = rho_l + s, k_p = s (rho_l + k). Chosen here:
        s = min(k_d/2, k_p/k_d) (then rho_l = k_d - s > 0 and k = k_p/s - rho_l > 0 whenever
        k_p < k_d^2), the saturation levels sigma_bar (m/s) and rho_bar (m/s^2), and Omega
        linear on [-sigma_bar, sigma_bar].
        """
        k_p, k_d = positive("k_p", k_p), positive("k_d", k_d)
        if not k_p < k_d * k_d:
            raise ValueError(f"k_p = {k_p} must be below k_d^2 = {k_d * k_d} for this construction")
        s = min(0.5 * k_d, k_p / k_d)
        rho_l = k_d - s
        k = k_p / s - rho_l
        sigma_bar, rho_bar = positive("sigma_bar", sigma_bar), positive("rho_bar", rho_bar)
        return cls(SigmoidSaturation(sigma_bar, sigma_bar / s), SigmoidSaturation(rho_bar, rho_bar / rho_l),
                   k, OmegaPolynomial(sigma_bar))

    def control(self, p, v) -> np.ndarray:
        """u(p, v) of (2.2.52)-(2.2.53), per axis."""
        return np.array([self.axis_jet(pi, vi)[0] for pi, vi in zip(p, v)])

    def jet(self, p: np.ndarray, v: np.ndarray) -> DoubleIntegratorJet:
        """u, q = dV/dv, their derivatives, V and W for the 3 axes (see module doc)."""
        cols = tuple(zip(self.axis_jet(p[0], v[0]), self.axis_jet(p[1], v[1]), self.axis_jet(p[2], v[2])))
        return DoubleIntegratorJet(*cols[:9], sum(cols[9]), sum(cols[10]))

    def axis_jet(self, p: float, v: float) -> tuple:
        """One axis: (u, u_p, u_v, u_pp, u_pv, u_vv, q, q_p, q_v, V, W), closed form.

        u = -rho(s) - k P A - sigma'(p) v A with s = Omega(v) + sigma(p), A = 1/Omega'(v),
        P = sigma(p) r(p, v); each term differentiated by the product and chain rules.
        """
        k = self.k
        sg, sg1, sg2, sg3 = self.sigma.derivatives(p)
        om, om1, om2, om3 = self.omega.derivatives(v)
        s = om + sg
        rh, rh1, rh2, _ = self.rho.derivatives(s)
        A = 1.0 / om1
        A_v = -om2 * A * A
        A_vv = (2.0 * om2 * om2 * A - om3) * A * A
        vA_v = A + v * A_v
        # r = (v + sigma)/(Omega(v) + sigma): 1 in the linear band, quotient rule outside
        if abs(v) <= self.omega.width:
            r = 1.0
            r_p = r_v = r_pp = r_pv = r_vv = 0.0
        else:
            r = (v + sg) / s
            r_p = sg1 * (1.0 - r) / s
            r_v = (1.0 - r * om1) / s
            r_pp = (sg2 * (1.0 - r) - 2.0 * r_p * sg1) / s
            r_pv = -(r_v * sg1 + r_p * om1) / s
            r_vv = -(2.0 * r_v * om1 + r * om2) / s
        P = sg * r
        P_p = sg1 * r + sg * r_p
        P_v = sg * r_v
        P_pp = sg2 * r + 2.0 * sg1 * r_p + sg * r_pp
        P_pv = sg1 * r_v + sg * r_pv
        P_vv = sg * r_vv
        u = -rh - k * P * A - sg1 * v * A
        u_p = -rh1 * sg1 - k * P_p * A - sg2 * v * A
        u_v = -rh1 * om1 - k * (P_v * A + P * A_v) - sg1 * vA_v
        u_pp = -rh2 * sg1 * sg1 - rh1 * sg2 - k * P_pp * A - sg3 * v * A
        u_pv = -rh2 * sg1 * om1 - k * (P_pv * A + P_p * A_v) - sg2 * vA_v
        u_vv = (-rh2 * om1 * om1 - rh1 * om2 - k * (P_vv * A + 2.0 * P_v * A_v + P * A_vv)
                - sg1 * (2.0 * A_v + v * A_vv))
        q, q_p, q_v = s * om1, sg1 * om1, om1 * om1 + s * om2
        V = k * self.sigma.integral(p) + 0.5 * s * s  # (2.2.54)
        W = k * sg * sg + om1 * s * rh  # (2.2.56)
        return u, u_p, u_v, u_pp, u_pv, u_vv, q, q_p, q_v, V, W

    def lyapunov(self, p, v) -> float:
        """V_xi (2.2.54), summed over axes."""
        return float(sum(self.axis_jet(pi, vi)[9] for pi, vi in zip(p, v)))

    def lyapunov_rate(self, p, v) -> float:
        """W_xi (2.2.56) = -dV_xi f along the closed loop, summed over axes (positive definite)."""
        return float(sum(self.axis_jet(pi, vi)[10] for pi, vi in zip(p, v)))
