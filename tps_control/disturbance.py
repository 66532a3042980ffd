"""Disturbance estimation with a smooth projection (thesis (2.4.24)-(2.4.28), later (2.6.28)),
and its 3-D force form for the quadrotor (``ForceDisturbanceEstimator``).

The thesis cites "Proj as defined in [55]" without printing it. Used here: the smooth
projection operator of Pomet & Praly (1992), in the form popularised by Lavretsky
("Robust and Adaptive Control", 2013, Def. 11.3), for the convex set
|b_hat| <= b_max + eps with the convex function

    f(b_hat) = (|b_hat|^2 - b_max^2) / (eps^2 + 2 eps b_max)    (0 on |b_hat| = b_max, 1 on b_max + eps)

    Proj(y, b_hat) = y - f (grad f . y) grad f / |grad f|^2   if f > 0 and grad f . y > 0
                   = y                                          otherwise.

Why this one: it is Lipschitz in (y, b_hat) (so the closed loop has unique solutions),
it keeps b_hat in |b_hat| <= b_max + eps for any y (on the outer boundary f = 1 and the
outward component of y is removed), and for any true b with |b| <= b_max it satisfies
(b - b_hat)(y - Proj(y, b_hat)) <= 0, which is what the Lyapunov inequality (2.4.28)
needs: the projection can only make V_xtilde decrease faster.

Regressor (``regressor``): "full" is (2.4.26) as printed, y = dV_x[Phi] with both blocks of
Phi = (0, n n^T r/(M+m), 0, S(n) r/(M L)). "translational" keeps only the velocity block,
y = dV_x[(0, n n^T r/(M+m), 0, 0)]: the thrust error's effect on the load's acceleration,
not its (small, r ~ n) torque on the cable. Why it exists: r depends on tau, which feeds
back e_omega, so the omega block is roughly -v_omega e_omega^T Pi(n) tau / |U_x|, quadratic
in the cable-rate error. Measured cable rates are noisy (omega = n x (V - v)/L from two
mocap velocity estimates), and that quadratic term turns the noise into a negative mean of
y: with the SIL mocap chain (0.5 mm, 200 Hz, jerk_psd 1000: 0.037 m/s per body) the full
regressor pins b_hat at -0.45 N against a true +0.2 N and the load climbs 2 m
(``test_core_slung_load``). The translational one is not the thesis law: V_xtilde' gains the
cross term (b - b_hat) dV_x[(0, 0, 0, S(n) r/(M L))], so (2.4.28) is not guaranteed; the
tests check convergence along the simulated trajectories instead.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.errors import finite_scalar, finite_vector, non_negative, positive


def smooth_projection(y, b_hat, b_max: float, eps: float):
    """Proj(y, b_hat) for scalar or vector y, b_hat (see module docstring)."""
    y = np.asarray(y, dtype=float)
    b = np.asarray(b_hat, dtype=float)
    f = (float(b @ b) if b.ndim else float(b * b)) - b_max * b_max
    f /= eps * eps + 2.0 * eps * b_max
    grad = 2.0 * b / (eps * eps + 2.0 * eps * b_max)
    gy = float(np.sum(grad * y))
    if f > 0.0 and gy > 0.0:
        return y - f * gy * grad / float(np.sum(grad * grad))
    return y


class _ProjectedEstimator:
    """What both estimators share: gain, bound, freeze/resume and the hold-interval clock.

    The controller calls ``advance_to(t)`` before evaluating its law (b_hat over the last
    hold interval, with the y it held) and ``hold(y)`` after (the regressor for the next
    interval). A gap longer than ``max_step`` s (an outage, a refused state, output withheld)
    is integrated as max_step only: y belongs to a command that was not held that long.
    """

    def __init__(self, k_b: float, eps: float | None, b_max: float | None, max_step: float):
        self.k_b = positive("k_b", k_b)
        self.eps = None if eps is None else positive("eps", eps)
        self.b_max = None if b_max is None else non_negative("b_max", b_max)
        self.max_step = positive("max_step", max_step)
        self.frozen = False
        self._t_last: float | None = None
        self.y_held = None

    @property
    def bound(self) -> float:
        """|b_hat| never exceeds bound = b_max + eps."""
        return self.b_max + self.eps

    def freeze(self) -> None:
        self.frozen = True

    def resume(self) -> None:
        self.frozen = False

    def advance_to(self, t: float) -> None:
        """Integrate b_hat from the last call's time to t with the held y."""
        if self._t_last is not None and self.y_held is not None:
            self.advance(min(t - self._t_last, self.max_step), self.y_held)
        self._t_last = t

    def hold(self, y) -> None:
        """The regressor y for the coming hold interval."""
        self.y_held = y


class ThrustDisturbanceEstimator(_ProjectedEstimator):
    """Estimate b_hat of a constant thrust disturbance b (N), |b| <= b_max, (2.4.24)-(2.4.28).

    The composite Lyapunov function is (2.4.27) V_xtilde = V_x + (b - b_hat)^2 / k_b. If the
    disturbance enters the TPS as x' = f_x + Phi b (2.4.23) and y = dV_x[Phi], then
    V_xtilde' = -W_x + (b - b_hat)(y - (2/k_b) b_hat'), so the update law is

        b_hat' = (k_b / 2) Proj(y, b_hat),

    giving V_xtilde' = -W_x + (b - b_hat)(y - Proj(y, b_hat)) <= -W_x. (The extraction loses
    where k_b sits in (2.4.26); this placement keeps (2.4.27) as printed.) Between control
    updates b_hat is advanced by an explicit Euler step of the held y; ``regressor`` says which
    blocks of Phi make y (module docstring). ``freeze`` holds b_hat
    (take-off and landing, when the cable model does not apply); ``reset`` restarts it.
    """

    REGRESSORS = ("full", "translational")

    def __init__(self, k_b: float = 5.0, eps: float = 0.3, b_max: float = 0.5, b_hat: float = 0.0,
                 regressor: str = "full", max_step: float = 0.05):
        if regressor not in self.REGRESSORS:
            raise ValueError(f"regressor = {regressor!r}: not one of {list(self.REGRESSORS)}")
        self.regressor = regressor
        super().__init__(k_b, eps, b_max, max_step)
        self.reset(b_hat)

    def reset(self, b_hat: float = 0.0) -> None:
        b_hat = finite_scalar("b_hat", b_hat)
        if abs(b_hat) > self.bound:
            raise ValueError(f"b_hat = {b_hat} outside |b_hat| <= b_max + eps = {self.bound}")
        self.b_hat = b_hat

    def rate(self, y: float) -> float:
        """b_hat' = (k_b/2) Proj(y, b_hat)."""
        return 0.5 * self.k_b * float(smooth_projection(y, self.b_hat, self.b_max, self.eps))

    def advance(self, dt: float, y: float) -> None:
        """Euler step of length dt (s) with y held; no-op while frozen."""
        if self.frozen or not dt > 0.0:
            return
        y = finite_scalar("y", y)
        b = self.b_hat + dt * self.rate(y)
        # the continuous law keeps |b_hat| <= bound; an Euler step can overshoot by O(dt^2)
        self.b_hat = math.copysign(min(abs(b), self.bound), b)


class ForceDisturbanceEstimator(_ProjectedEstimator):
    """Estimate a constant world force b (N) on a quadrotor (wind, a mis-set mass, a thrust
    model error), |b| <= b_max: the design of 2.4 carried to a 3-D force entering v'.

    b enters the quadrotor's TPS (2.3.20) as e_v' = T r - g(t) + b/m, i.e. x' = f_x + Phi b with
    Phi = (0, I/m, 0, 0). The controller flies g_hat(t) = g(t) - b_hat/m (with g_hat' carrying
    -b_hat'/m), so the TPS sees the mismatch (b - b_hat)/m. With y = dV_xbar[(0, e_k, 0, 0)]_k,
    the velocity gradient of V_xbar (2.2.33), and the extended

        V_tilde = V_xbar + |b - b_hat|^2 / (k_b m^2),

    V_tilde' = -W_xbar + (b - b_hat)^T (y - 2 b_hat' / (k_b m)) / m, so the update law

        b_hat' = (k_b m / 2) Proj(y, b_hat)

    gives V_tilde' = -W_xbar + (b - b_hat)^T (y - Proj(y, b_hat)) / m <= -W_xbar. In
    acceleration units (b_hat/m)' = (k_b/2) Proj(y, .): k_b does not depend on the mass, so
    one default serves an IRIS and a 30 g vehicle. The claim is exact at rate level with
    omega = omega_cl (y does not depend on g_hat', so b_hat' enters g_hat' without an
    algebraic loop). At torque level it is not the Lyapunov design: V_x's omega block would
    put g_hat' into y (that algebraic loop diverged in simulation) and tau would need
    b_hat'' (it depends on the unknown b), so the same V_xbar regressor is flown with g_hat''
    = g''. That works while the estimator is slower than the backstepping's omega loop: at
    the thesis gains (k_omega = 1 /s) k_b = 1 converges (a 1 N wind: within 5 % in 3.3 s),
    k_b = 2 does not (a limit cycle of ~0.1 m). Hence the default k_b = 1; at rate level
    (thrust + body rates, the interface ArduPilot flies) the shipped config uses 4.

    ``b_max`` (N) defaults to 30 % of the vehicle's weight and ``eps`` to b_max / 10; both
    are fixed when the controller binds the estimator to its vehicle (``bind``).
    """

    def __init__(self, k_b: float = 1.0, b_max: float | None = None, eps: float | None = None,
                 b_hat=(0.0, 0.0, 0.0), max_step: float = 0.05):
        super().__init__(k_b, eps, b_max, max_step)
        self.mass: float | None = None
        self._b_hat0 = finite_vector("b_hat", b_hat)
        self.b_hat = self._b_hat0.copy()

    def bind(self, mass: float, gravity: float) -> "ForceDisturbanceEstimator":
        """Fix the vehicle mass (kg) and the default bounds; the controller calls this."""
        self.mass = positive("mass", mass)
        if self.b_max is None:
            self.b_max = 0.3 * mass * gravity
        if self.eps is None:
            self.eps = 0.1 * self.b_max if self.b_max > 0.0 else 0.01 * mass * gravity
        self.reset(self._b_hat0)
        return self

    def reset(self, b_hat=(0.0, 0.0, 0.0)) -> None:
        b_hat = finite_vector("b_hat", b_hat)
        if self.b_max is not None and float(np.linalg.norm(b_hat)) > self.bound:
            raise ValueError(f"|b_hat| = {np.linalg.norm(b_hat):.4g} N outside b_max + eps = {self.bound:.4g} N")
        self.b_hat = b_hat

    def rate(self, y) -> np.ndarray:
        """b_hat' = (k_b m / 2) Proj(y, b_hat) (N/s); zero while frozen."""
        if self.frozen:
            return np.zeros(3)
        return (0.5 * self.k_b * self.mass) * smooth_projection(y, self.b_hat, self.b_max, self.eps)

    def advance(self, dt: float, y) -> None:
        """Euler step of length dt (s) with y held; no-op while frozen."""
        if self.frozen or not dt > 0.0:
            return
        b = self.b_hat + dt * self.rate(finite_vector("y", y))
        size = float(np.linalg.norm(b))
        self.b_hat = b if size <= self.bound else b * (self.bound / size)
