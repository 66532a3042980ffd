"""The backstepping controller of the thrust-propelled system, thesis Section 2.2.4.

Abstract system (2.2.10): p' = v, v' = T n - g(t), n' = S(omega) n, omega' = Pi(n) tau,
with n in S^2, n^T omega = 0, T the thrust (acceleration units, m/s^2) and tau the
"torque" (rad/s^2). ``g`` is the time-varying gravity term (2.2.11); for trajectory
tracking g(t) = g e3 + p_star''(t) and the state is the tracking error (Section 2.3).

The law, in three steps:

1. T_vec = g(t) + u_di(p, v) (2.2.19), n_cl = T_vec/|T_vec| (2.2.22), T = n^T T_vec (2.2.26).
2. xi = 1 - n^T n_cl (2.2.30); omega_ncl = S(n_cl) T_vec'/|T_vec| (2.2.31), the derivative
   taken along f_xi^cl, i.e. with v' = T n - g;
   omega_cl = omega_ncl - k_theta S(n_cl) n - |T_vec|/V_theta'(xi) S(n) dV_di/dv (2.2.35).
3. tau_omega_cl = d/dt omega_cl along p' = v, v' = T n - g, n' = S(omega) n (2.2.38);
   e_omega = S(n)(omega - omega_cl) (2.2.41);
   tau = Pi(n) tau_omega_cl + S(n) omega_cl n^T omega_cl + k_omega S(n) e_omega
         + V_theta'(xi)/v_omega S(n) n_cl (2.2.45).

The thesis defers the intermediate derivatives of (2.2.44)-(2.2.49) to its ECC'16 paper;
here tau_omega_cl is the exact time derivative, obtained by differentiating every
quantity of steps 1-2 once more along that flow (product and chain rule, written out in
``control``), and ``test_core_tps`` checks it against finite differences of omega_cl.
With it, V_x = V_di + V_theta(xi) + v_omega |e_omega|^2 / 2 (2.2.43) obeys
V_x' = -W_x, W_x = W_di + k_theta V_theta'(xi) |S(n) n_cl|^2 + k_omega v_omega |e_omega|^2
((2.2.37), (2.2.46)), which the tests also check along simulated trajectories.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.double_integrator import BoundedDoubleIntegrator
from tps_control.errors import ControllerDomainError, ControllerInputError, finite_vector, positive
from tps_control.vec3 import add, cross, dot, lin, mul, norm, scale, sub


@dataclass(frozen=True)
class LinearVTheta:
    """V_theta(s) = v_theta s, the choice for eps > 2 in (2.2.29): n may settle at -n_star."""

    v_theta: float

    eps = math.inf

    def __post_init__(self):
        object.__setattr__(self, "v_theta", positive("v_theta", self.v_theta))

    def __call__(self, s: float) -> float:
        return self.v_theta * s

    def derivatives(self, s: float) -> tuple[float, float, float]:
        """(V, V', V'') at s."""
        return self.v_theta * s, self.v_theta, 0.0


@dataclass(frozen=True)
class BarrierVTheta:
    """V_theta(s) = v_theta s (eps^a - s^a)^(-1/a), the barrier choice for eps <= 2 (2.2.29).

    It grows without bound as s -> eps, so n never leaves the cone {1 - n^T n_cl < eps}
    and converges to n_star (Theorem 2.2.8). V' = v_theta eps^a (eps^a - s^a)^(-1/a - 1),
    V'' = v_theta eps^a (1 + a) s^(a-1) (eps^a - s^a)^(-1/a - 2).
    """

    v_theta: float
    eps: float
    alpha: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "v_theta", positive("v_theta", self.v_theta))
        eps = positive("eps", self.eps)
        if eps > 2.0:
            raise ValueError(f"eps = {eps} > 2: use LinearVTheta (the barrier is for eps <= 2)")
        if not self.alpha >= 1.0:
            raise ValueError(f"alpha must be >= 1 (2.2.29), got {self.alpha!r}")

    def derivatives(self, s: float) -> tuple[float, float, float]:
        a, k = self.alpha, self.v_theta
        ea = self.eps**a
        d = ea - s**a
        if not d > 0.0:
            raise ControllerDomainError(
                f"xi = 1 - n^T n_cl = {s:.6g} >= eps = {self.eps}: outside the barrier domain"
            )
        base = d ** (-1.0 / a)
        return k * s * base, k * ea * base / d, k * ea * (1.0 + a) * s ** (a - 1.0) * base / (d * d)

    def __call__(self, s: float) -> float:
        return self.derivatives(s)[0]


@dataclass(frozen=True)
class TPSOutput:
    """Result of one evaluation of the TPS law; units of the abstract system."""

    T: float  # thrust (2.2.26), m/s^2
    tau: np.ndarray | None  # torque (2.2.45), rad/s^2 (None when torque=False)
    V: float  # V_x (2.2.43), or V_xbar (2.2.33) when torque=False
    W: float  # W_x (2.2.46) = -dV_x/dt along the closed loop, or W_xbar (2.2.37)
    T_vec: np.ndarray  # desired force per unit mass T_cl (2.2.19), m/s^2
    n_cl: np.ndarray  # desired thrust direction (2.2.22)
    omega_cl: np.ndarray  # desired angular velocity (2.2.35), rad/s
    tau_omega_cl: np.ndarray | None  # its time derivative (2.2.38), rad/s^2
    e_omega: np.ndarray | None  # backstepping error (2.2.41), rad/s
    xi: float  # 1 - n^T n_cl (2.2.30)
    u_di: np.ndarray  # double-integrator input, m/s^2
    V_di: float
    W_di: float
    _steps: "_Steps12" = field(default=None, repr=False, compare=False)


class TPSController:
    """Control law u_x^cl = (T^cl, tau^cl) of (2.2.47) for the thrust-propelled system.

    ``v_theta``/``eps`` choose V_theta: eps=None (default) gives the linear V_theta(s) =
    v_theta s; eps <= 2 gives the barrier of (2.2.29) with gain v_theta. ``k_theta`` (1/s),
    ``v_omega`` and ``k_omega`` (1/s) are the gains of (2.2.35) and (2.2.45) named as in
    Section 2.4.6, whose values are the defaults.
    """

    def __init__(
        self,
        di: BoundedDoubleIntegrator | None = None,
        v_theta: float = 50.0,
        k_theta: float = 1.0,
        v_omega: float = 50.0,
        k_omega: float = 1.0,
        eps: float | None = None,
        alpha: float = 1.0,
    ):
        self.di = di if di is not None else BoundedDoubleIntegrator()
        self.V_theta = LinearVTheta(v_theta) if eps is None else BarrierVTheta(v_theta, eps, alpha)
        self.k_theta = positive("k_theta", k_theta)
        self.v_omega = positive("v_omega", v_omega)
        k_omega = float(k_omega)
        if not (math.isfinite(k_omega) and k_omega >= 0.0):
            raise ValueError(f"k_omega must be finite and >= 0 (2.2.45), got {k_omega!r}")
        self.k_omega = k_omega

    def control(self, p, v, n, omega, g, g_dot, g_ddot, check: bool = True,
                torque: bool = True) -> TPSOutput:
        """Evaluate (2.2.26) and (2.2.45) at the state (p, v, n, omega) and g, g', g''.

        Arguments are 3-vectors (arrays or sequences); check=False skips the input
        checks for callers that have made them (the quadrotor controller).
        torque=False stops after the second step, for rate-level outputs: tau,
        tau_omega_cl and e_omega are then None, and V, W are V_xbar (2.2.33) and
        W_xbar (2.2.37), the pair that matches a vehicle whose omega follows omega_cl.
        """
        if check:
            p, v, n, omega, g, g_dot, g_ddot = self._checked(p, v, n, omega, g, g_dot, g_ddot)
        # Tuples of floats inside: see vec3 for why.
        p, v, n, omega, g, g_dot, g_ddot = (
            x.tolist() if isinstance(x, np.ndarray) else [float(c) for c in x]
            for x in (p, v, n, omega, g, g_dot, g_ddot)
        )
        c = _Steps12(self, p, v, n, g, g_dot, g_ddot)
        arr = np.array
        if not torque:
            return TPSOutput(c.T, None, c.V, c.W, arr(c.T_vec), arr(c.n_cl), arr(c.omega_cl), None, None,
                             c.xi, arr(c.di.u), c.di.V, c.di.W, c)
        # Third step: tau_omega_cl (2.2.38) is the derivative along the flow
        # (t, p, v, n)' = (1, v, a, omega x n), a = T n - g.
        n_dot = cross(omega, n)
        tau_omega_cl = c.d_omega_cl(1.0, v, c.a, n_dot)[0]
        e_omega = cross(n, sub(omega, c.omega_cl))  # (2.2.41)
        tau = lin(  # (2.2.45)
            1.0, tau_omega_cl, -dot(n, tau_omega_cl), n,
            dot(n, c.omega_cl), cross(n, c.omega_cl),
            self.k_omega, cross(n, e_omega),
            -c.Vt1 / self.v_omega, c.ncl_x_n,
        )
        e2 = dot(e_omega, e_omega)
        V = c.V + 0.5 * self.v_omega * e2  # (2.2.43)
        W = c.W + self.k_omega * self.v_omega * e2  # (2.2.46)
        c.e_omega = e_omega
        return TPSOutput(c.T, arr(tau), V, W, arr(c.T_vec), arr(c.n_cl), arr(c.omega_cl), arr(tau_omega_cl),
                         arr(e_omega), c.xi, arr(c.di.u), c.di.V, c.di.W, c)

    def lyapunov_derivative(self, out: TPSOutput, d_v, d_omega, reduced: bool = False) -> float:
        """Directional derivative of ``out.V`` at ``out``'s state along (0, d_v, 0, d_omega).

        Used by disturbance estimators: a disturbance that enters v' and omega' as
        (d_v, d_omega) b changes V_x at the rate dV_x[(0, d_v, 0, d_omega)] b. For an output
        computed with torque=False, or with ``reduced``, it is the derivative of V_xbar
        (2.2.33), which has no omega block: d_omega must then be zero.
        """
        c = out._steps
        d_v = tuple(map(float, d_v))
        if c.e_omega is None or reduced:
            if any(map(float, d_omega)):
                raise ValueError("V_xbar (torque=False) has no omega block: d_omega must be zero")
            return dot(c.di.q, d_v) + c.Vt1 * c.d_xi_dv(d_v)
        d_omega = tuple(map(float, d_omega))
        if not any(d_v):          # omega_cl and xi do not depend on omega: nothing moves them
            return self.v_omega * dot(c.e_omega, cross(c.n, d_omega))
        d_wcl, d_xi = c.d_omega_cl(0.0, (0.0, 0.0, 0.0), d_v, (0.0, 0.0, 0.0))
        return (dot(c.di.q, d_v) + c.Vt1 * d_xi
                + self.v_omega * dot(c.e_omega, cross(c.n, sub(d_omega, d_wcl))))

    def _checked(self, p, v, n, omega, g, g_dot, g_ddot):
        names = ("p", "v", "n", "omega", "g", "g_dot", "g_ddot")
        p, v, n, omega, g, g_dot, g_ddot = (
            finite_vector(name, x) for name, x in zip(names, (p, v, n, omega, g, g_dot, g_ddot))
        )
        if abs(n @ n - 1.0) > 1e-6:
            raise ControllerInputError(f"n must be a unit vector, |n| = {math.sqrt(n @ n):.9g}")
        if abs(n @ omega) > 1e-6 * (1.0 + math.sqrt(omega @ omega)):
            raise ControllerInputError(f"omega must be orthogonal to n (2.2.4), n^T omega = {n @ omega:.3g}")
        self.check_gravity(g)
        return p, v, n, omega, g, g_dot, g_ddot

    def check_gravity(self, g: np.ndarray) -> None:
        """Definition 2.2.4 needs u_inf_z < g_z, so that |T_vec| >= g_z - u_inf > 0."""
        if not g[2] > self.di.u_inf:
            raise ControllerDomainError(
                f"g(t)_z = {g[2]:.4g} m/s^2 must exceed the double-integrator bound "
                f"u_inf = {self.di.u_inf:.4g} (Definition 2.2.4): the reference accelerates "
                "downwards too hard"
            )


class _Steps12:
    """Steps 1-2 of the law at one state, kept for derivatives along any direction.

    ``d_omega_cl(dt, dp, dv, dn)`` is the exact directional derivative of omega_cl (and
    of xi) in the direction (dt, dp, dv, dn) of (t, p, v, n): every quantity of (2.2.19)-
    (2.2.35) differentiated once more by the product and chain rules. Along the flow
    (1, v, a, omega x n) it is tau_omega_cl of (2.2.38).
    """

    __slots__ = ("tps", "p", "v", "n", "g", "g_dot", "g_ddot", "di", "T_vec", "N", "n_cl", "T", "a",
                 "T_dot", "N_dot", "n_cl_dot", "omega_ncl", "xi", "Vt", "Vt1", "Vt2", "c", "m",
                 "ncl_x_n", "omega_cl", "V", "W", "e_omega")

    def __init__(self, tps, p, v, n, g, g_dot, g_ddot):
        self.tps, self.p, self.v, self.n, self.g, self.g_dot, self.g_ddot = tps, p, v, n, g, g_dot, g_ddot
        di = self.di = tps.di.jet(p, v)
        T_vec = self.T_vec = add(g, di.u)  # (2.2.19)
        N = self.N = norm(T_vec)
        n_cl = self.n_cl = scale(1.0 / N, T_vec)  # (2.2.22)
        T = self.T = dot(n, T_vec)  # (2.2.26)
        a = self.a = lin(T, n, -1.0, g)  # v' with T = T^cl
        # T_vec' along f_xi^cl (2.2.31): p' = v, v' = a
        T_dot = self.T_dot = add(g_dot, add(mul(di.u_p, v), mul(di.u_v, a)))
        N_dot = self.N_dot = dot(n_cl, T_dot)
        self.n_cl_dot = lin(1.0 / N, T_dot, -N_dot / N, n_cl)
        self.omega_ncl = scale(1.0 / N, cross(n_cl, T_dot))  # (2.2.31)
        xi = self.xi = 1.0 - dot(n, n_cl)  # (2.2.30)
        self.Vt, self.Vt1, self.Vt2 = tps.V_theta.derivatives(xi)
        self.c = N / self.Vt1
        self.m = cross(n, di.q)  # S(n) dV_di/dv
        ncl_x_n = self.ncl_x_n = cross(n_cl, n)
        k_th = tps.k_theta
        self.omega_cl = lin(1.0, self.omega_ncl, -k_th, ncl_x_n, -self.c, self.m)  # (2.2.35)
        self.V = di.V + self.Vt  # (2.2.33)
        self.W = di.W + k_th * self.Vt1 * dot(ncl_x_n, ncl_x_n)  # (2.2.37)
        self.e_omega = None

    def d_xi_dv(self, dv) -> float:
        """D xi in the direction (0, 0, dv, 0): the one piece of d_omega_cl a V_xbar gradient
        needs (T_vec moves by u_v dv, n_cl with it), without the rest of that derivative."""
        dT_vec = mul(self.di.u_v, dv)
        dN = dot(self.n_cl, dT_vec)
        return -dot(self.n, lin(1.0 / self.N, dT_vec, -dN / self.N, self.n_cl))

    def d_omega_cl(self, dt, dp, dv, dn):
        """(D omega_cl, D xi) in the direction (dt, dp, dv, dn)."""
        di, n, v, N, n_cl, a = self.di, self.n, self.v, self.N, self.n_cl, self.a
        dT_vec = lin(dt, self.g_dot, 1.0, mul(di.u_p, dp), 1.0, mul(di.u_v, dv))
        dT = dot(dn, self.T_vec) + dot(n, dT_vec)
        da = lin(dT, n, self.T, dn, -dt, self.g_dot)
        # D of T_dot = g' + u_p v + u_v a
        d_up = add(mul(di.u_pp, dp), mul(di.u_pv, dv))
        d_uv = add(mul(di.u_pv, dp), mul(di.u_vv, dv))
        dT_dot = lin(dt, self.g_ddot, 1.0, mul(d_up, v), 1.0, mul(di.u_p, dv),
                     1.0, mul(d_uv, a), 1.0, mul(di.u_v, da))
        dN = dot(n_cl, dT_vec)
        dn_cl = lin(1.0 / N, dT_vec, -dN / N, n_cl)
        d_omega_ncl = lin(1.0 / N, cross(dn_cl, self.T_dot),
                          1.0, cross(n_cl, lin(1.0 / N, dT_dot, -dN / (N * N), self.T_dot)))
        d_xi = -(dot(dn, n_cl) + dot(n, dn_cl))
        Vt1 = self.Vt1
        dc = dN / Vt1 - N * self.Vt2 * d_xi / (Vt1 * Vt1)
        dm = add(cross(dn, di.q), cross(n, add(mul(di.q_p, dp), mul(di.q_v, dv))))
        k_th = self.tps.k_theta
        d_omega_cl = lin(1.0, d_omega_ncl, -k_th, cross(dn_cl, n), -k_th, cross(n_cl, dn),
                         -dc, self.m, -self.c, dm)
        return d_omega_cl, d_xi
