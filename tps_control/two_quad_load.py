"""Two quadrotors carrying one point load on two cables, thesis Section 2.7.

State z = (p, v, P1, V1, P2, V2) (2.7.1), cables taut: |P_i - p| = L_i (2.7.3); inputs U_i:
the total force vehicle i's thrust applies (N, world ENU; gravity acts apart) (2.7.2).
Model (2.7.7)-(2.7.12): a = sum_i T_i n_i / m - g e3, A_i = (U_i - T_i n_i)/M_i - g e3,
n_i = (P_i - p)/L_i, omega_i = S(n_i)(V_i - v)/L_i (2.7.13), and the tensions

    T = M(z)^-1 [m/M_i n_i^T U_i + m L_i |omega_i|^2]_i,   M(z) = m diag(1/M_i) + [n_i^T n_j]_ij.

(The extraction prints "m L_i ||V_i - v||^2"; the cable constraint d^2/dt^2 |P_i - p|^2 = 0
gives m |V_i - v|^2 / L_i = m L_i |omega_i|^2, which the tests derive.)

Outputs (2.7.46)-(2.7.48): the load's TPS state (p - p_star, v - p_star', n, omega) with
N = sum w_i n_i, n = N/|N| (2.7.18), omega = S(n) n' (2.7.19); the angle between the cables
theta = arccos(n1^T n2) and its rate omega_theta; and omega_psi, the rotation rate of the
cables' plane about n. The thesis takes theta, omega_theta, omega_psi from [64] without
printing them; here omega_psi is the angular velocity about n of its frame R_n^1 =
[n, Pi(n) n1/|.|, S(n) n1/|.|] (2.7.28): omega_psi = (R_n^1 e3)^T d/dt (R_n^1 e2).

The law (2.7.32)-(2.7.41) chooses U1, U2 so that the closed loop is (2.7.50)-(2.7.53):

    T_i = m T w_i / |N|        (then m p'' = sum T_i n_i - m g e3 = m (T n - g e3): (2.7.51))
    omega' = Pi(n) tau         (the TPS field (2.7.51); n^T omega' = 0 holds by itself)
    theta'' = tau_theta        ((2.7.52))
    omega_psi' = tau_psi       ((2.7.53))

six conditions affine in (U1, U2) in R^6. The thesis omits tau_tilde_2, tau_tilde_theta_4 and
tau_tilde_psi_3 "for brevity"; here the map U -> (T_i, omega', theta'', omega_psi') is formed
exactly at each step and the 6x6 system solved: where it is invertible the U meeting the six
conditions is unique, so this is the law (2.7.32)-(2.7.41) with those terms included. The
derivatives along the flow (omega', theta'', omega_psi' depend on U through omega_i' =
S(n_i)(A_i - a)/L_i) are taken by complex-step differentiation of the closed-form omega,
omega_theta, omega_psi (exact to rounding: no subtraction) along the five directions
(n_i' = S(omega_i) n_i with omega_i' = 0, and a basis of the four omega_i' tangent
directions). The resolution of (2.7.52)'s sign: the extraction reads omega_theta' =
theta_star'' + tau_theta; with tau_theta of (2.7.54) that would not converge, so theta'' =
tau_theta (the error obeys omega_e' = tau_theta - theta_star'' = -k_omega_theta omega_e -
k_theta sin(theta_e)), which the tests check along the closed loop.

Singular set (2.7.17): n1^T n2 in {+-1, -w1/w2, -w2/w1} (cables parallel, or one at right
angles to n): the decoupling map is singular there. The law reports the margin and refuses
(ControllerDomainError) closer than ``singular_margin``; it never divides by it.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from tps_control.errors import ControllerDomainError, ControllerInputError, finite_scalar, finite_vector, positive
from tps_control import slung_load
from tps_control.geometry import cross
from tps_control.tps import TPSController, TPSOutput
from tps_control.trajectories import Trajectory

_E3 = np.array((0.0, 0.0, 1.0))
_STEP = 1e-30          # complex step: exact first derivatives (no cancellation)


@dataclass(frozen=True)
class TwoQuadLoadParams:
    """M1, M2: vehicle masses (kg); m: load mass (kg); L1, L2: cable lengths (m); w1, w2 > 0
    with w1 + w2 = 1: the load's share per vehicle (T1/T2 = w1/w2, (2.7.16), (2.7.25))."""

    M1: float
    M2: float
    m: float
    L1: float
    L2: float
    w1: float = 0.5
    w2: float = 0.5
    gravity: float = 9.81

    def __post_init__(self):
        for name in ("M1", "M2", "m", "L1", "L2", "w1", "w2", "gravity"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if abs(self.w1 + self.w2 - 1.0) > 1e-9:
            raise ValueError(f"w1 + w2 must be 1 (2.7.16), got {self.w1} + {self.w2}")


@dataclass(frozen=True)
class TwoQuadLoadCommand:
    """One output. N, rad, rad/s; world ENU."""

    force1_world: np.ndarray    # U_1: vehicle 1's total thrust force (gravity acts apart)
    force2_world: np.ndarray    # U_2
    tensions: tuple             # (T1, T2) the law gives the cables (N): T_i = m T w_i/|N|
    cable_angle: float          # theta = arccos(n1^T n2) (rad)
    cable_angle_reference: float  # theta_star (rad)
    rotation_rate: float        # omega_psi (rad/s)
    lyapunov: float             # V_x of the load's TPS (2.2.43)
    lyapunov_rate: float        # W_x (2.2.46)
    position_error: np.ndarray  # p - p_star (m)
    reference: np.ndarray       # p_star (m)
    direction: np.ndarray       # n (2.7.18)
    singular_margin: float      # min(sin theta, |n1^T n|, |n2^T n|): distance to (2.7.17)
    yaw_reference: float        # the trajectory's heading (rad): the law leaves the vehicles' yaw free
    tps: TPSOutput


def tensions(prm: TwoQuadLoadParams, n1, n2, w1, w2, U1, U2) -> np.ndarray:
    """(T1, T2) of (2.7.11)-(2.7.12), N, with the restored m L_i |omega_i|^2 terms."""
    m = prm.m
    c = float(n1 @ n2)
    Mz = np.array(((m / prm.M1 + 1.0, c), (c, m / prm.M2 + 1.0)))
    rhs = np.array((m / prm.M1 * float(n1 @ U1) + m * prm.L1 * float(w1 @ w1),
                    m / prm.M2 * float(n2 @ U2) + m * prm.L2 * float(w2 @ w2)))
    return np.linalg.solve(Mz, rhs)


def cable_state(P1, V1, P2, V2, p, v, L1: float, L2: float):
    """(n1, omega1, n2, omega2) of (2.7.10), (2.7.13): each cable as 2.4's (2.4.7)-(2.4.8)."""
    return slung_load.cable_state(P1, V1, p, v, L1) + slung_load.cable_state(P2, V2, p, v, L2)


def _outputs(x, w1: float, w2: float):
    """(omega (3), omega_theta, omega_psi) from x = (n1, n2, omega1, omega2) (12 numbers, real
    or complex: the complex step differentiates this). Norms as sqrt(x.x), never abs."""
    a0, a1, a2, b0, b1, b2, p0, p1, p2, q0, q1, q2 = x
    # n_i' = omega_i x n_i
    da = (p1 * a2 - p2 * a1, p2 * a0 - p0 * a2, p0 * a1 - p1 * a0)
    db = (q1 * b2 - q2 * b1, q2 * b0 - q0 * b2, q0 * b1 - q1 * b0)
    N = (w1 * a0 + w2 * b0, w1 * a1 + w2 * b1, w1 * a2 + w2 * b2)
    k = 1.0 / cmath.sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2])
    n = (k * N[0], k * N[1], k * N[2])
    dN = (w1 * da[0] + w2 * db[0], w1 * da[1] + w2 * db[1], w1 * da[2] + w2 * db[2])
    s = n[0] * dN[0] + n[1] * dN[1] + n[2] * dN[2]
    dn = (k * (dN[0] - s * n[0]), k * (dN[1] - s * n[1]), k * (dN[2] - s * n[2]))   # Pi(n) N'/|N|
    om = (n[1] * dn[2] - n[2] * dn[1], n[2] * dn[0] - n[0] * dn[2], n[0] * dn[1] - n[1] * dn[0])   # (2.7.19)
    c = a0 * b0 + a1 * b1 + a2 * b2                        # cos theta
    dc = da[0] * b0 + da[1] * b1 + da[2] * b2 + a0 * db[0] + a1 * db[1] + a2 * db[2]
    om_theta = -dc / cmath.sqrt(1.0 - c * c)               # theta' = -(cos theta)'/sin theta
    # frame R_n^1 = [n, chat, bhat]: d = Pi(n) n1, chat = d/|d|, bhat = n x chat = S(n) n1/|d|
    na = n[0] * a0 + n[1] * a1 + n[2] * a2
    d = (a0 - na * n[0], a1 - na * n[1], a2 - na * n[2])
    kd = 1.0 / cmath.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    bh = (kd * (n[1] * a2 - n[2] * a1), kd * (n[2] * a0 - n[0] * a2), kd * (n[0] * a1 - n[1] * a0))
    # omega_psi = bhat^T chat' = bhat^T d'/|d|, d' = n1' - (n^T n1)' n - (n^T n1) n', bhat ⟂ n
    om_psi = kd * ((bh[0] * da[0] + bh[1] * da[1] + bh[2] * da[2])
                   - na * (bh[0] * dn[0] + bh[1] * dn[1] + bh[2] * dn[2]))
    return om + (om_theta, om_psi)


def _tangent_basis(n) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning n^perp (n a unit vector)."""
    x, y, z = n.tolist()
    if abs(x) < 0.9:       # e1 = Pi(n) e_x / |.|
        k = 1.0 / math.sqrt(1.0 - x * x)
        e1 = np.array((k * (1.0 - x * x), -k * x * y, -k * x * z))
    else:                  # e1 = Pi(n) e_y / |.|
        k = 1.0 / math.sqrt(1.0 - y * y)
        e1 = np.array((-k * x * y, k * (1.0 - y * y), -k * y * z))
    return e1, cross(n, e1)


def _as_reference(name: str, x):
    """A number or a function of t as t -> (value, rate, acceleration): a number is constant;
    a function returning one float is differentiated by a central 5-point rule (h = 1e-3 s);
    one returning three floats gives its own derivatives."""
    if callable(x):
        def ref(t):
            y = x(t)
            if np.ndim(y) == 0:
                h = 1e-3
                f = [float(x(t + k * h)) for k in (-2, -1, 1, 2)]
                y0 = float(y)
                return (y0, (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h),
                        (-f[0] + 16 * f[1] - 30 * y0 + 16 * f[2] - f[3]) / (12 * h * h))
            y = tuple(float(c) for c in y)
            if len(y) != 3:
                raise ValueError(f"{name}(t) must return a number or (value, rate, acceleration)")
            return y
        return ref
    c = finite_scalar(name, x)
    return lambda t: (c, 0.0, 0.0)


class TwoQuadLoadController:
    """The law of 2.7: ``trajectory`` the load's p_star (C4, tps_control.trajectories),
    ``cable_angle`` theta_star (rad; a number or a function of t), ``rotation_rate``
    omega_psi_star (rad/s; the same), ``tps`` the load's TPS law (default: Section 2.2's with the
    gains of 2.4.6; the thesis uses [66]'s), ``k_omega_theta``, ``k_theta``, ``k_omega_psi`` the
    gains of (2.7.54)-(2.7.55) (defaults 2.7.6's: 6, 4, 1). ``cable_tolerance`` (m): a measured
    |P_i - p| further than this from L_i is a ControllerInputError (a glitch or a slack cable).
    ``singular_margin``: the law refuses states this close to the singular set (2.7.17)."""

    def __init__(self, params: TwoQuadLoadParams, trajectory: Trajectory, cable_angle=math.radians(30.0),
                 rotation_rate=0.0, tps: TPSController | None = None, k_omega_theta: float = 6.0,
                 k_theta: float = 4.0, k_omega_psi: float = 1.0, cable_tolerance: float = 0.05,
                 singular_margin: float = 0.05):
        self.params = params
        self.trajectory = trajectory
        self.cable_angle = _as_reference("cable_angle", cable_angle)
        self.rotation_rate = _as_reference("rotation_rate", rotation_rate)
        self.tps = tps if tps is not None else TPSController()
        self.k_omega_theta = positive("k_omega_theta", k_omega_theta)
        self.k_theta = positive("k_theta", k_theta)
        self.k_omega_psi = positive("k_omega_psi", k_omega_psi)
        self.cable_tolerance = positive("cable_tolerance", cable_tolerance)
        self.singular_margin = positive("singular_margin", singular_margin)
        self._g_e3 = params.gravity * _E3

    def update(self, t: float, p, v, P1, V1, P2, V2) -> TwoQuadLoadCommand:
        """Forces U1, U2 at t (s) for the load (p, v) and vehicles (P_i, V_i), world ENU."""
        t = finite_scalar("t", t)
        p, v, P1, V1, P2, V2 = (finite_vector(k, x) for k, x in
                                (("p", p), ("v", v), ("P1", P1), ("V1", V1), ("P2", P2), ("V2", V2)))
        prm = self.params
        for i, (P, L) in enumerate(((P1, prm.L1), (P2, prm.L2)), start=1):
            d = float(np.linalg.norm(P - p))
            if abs(d - L) > self.cable_tolerance:
                raise ControllerInputError(f"cable {i}: |P{i} - p| = {d:.4f} m, L{i} = {L} m (tolerance "
                                           f"{self.cable_tolerance} m): a mocap glitch or a slack cable")
        n1, om1, n2, om2 = cable_state(P1, V1, P2, V2, p, v, prm.L1, prm.L2)
        w1, w2 = prm.w1, prm.w2
        N = w1 * n1 + w2 * n2
        normN = float(np.linalg.norm(N))
        n = N / normN
        c12 = float(n1 @ n2)
        margin = min(math.sqrt(max(0.0, 1.0 - c12 * c12)), abs(float(n1 @ n)), abs(float(n2 @ n)))
        if margin < self.singular_margin:
            raise ControllerDomainError(
                f"the cables are {margin:.3f} from the singular set (2.7.17) (n1^T n2 = {c12:.4f}; "
                f"margin {self.singular_margin}): parallel cables, or one at right angles to n")
        # the outputs and their flow derivatives (module docstring), in plain floats: this runs
        # at the mocap rate
        xl = n1.tolist() + n2.tolist() + om1.tolist() + om2.tolist()

        def d_outputs(direction):
            """(outputs, their derivative along ``direction``): one complex evaluation."""
            out = _outputs([complex(a, _STEP * b) for a, b in zip(xl, direction)], w1, w2)
            return [c.real for c in out], [c.imag / _STEP for c in out]
        y0, drift = d_outputs(cross(om1, n1).tolist() + cross(om2, n2).tolist() + [0.0] * 6)
        omega, om_theta, om_psi = np.array(y0[:3]), y0[3], y0[4]
        e1, e2 = _tangent_basis(n)
        (f0, f1, f2), (h0, h1, h2) = e1.tolist(), e2.tolist()

        def rows(dy):        # the law's four rows: e1^T omega', e2^T omega', theta'', omega_psi'
            return (f0 * dy[0] + f1 * dy[1] + f2 * dy[2], h0 * dy[0] + h1 * dy[1] + h2 * dy[2], dy[3], dy[4])
        # T(U) = Tc + Tu U (2.7.11); e^T omega_i' = r^T (A_i - a) with r = (e x n_i)/L_i and
        # A_i - a = U_i/M_i - T_i n_i/M_i - (T_1 n_1 + T_2 n_2)/m; r ⟂ n_i leaves
        # r^T U_i / M_i - T_j r^T n_j / m (j the other cable; gravity cancels)
        m = prm.m
        det = (m / prm.M1 + 1.0) * (m / prm.M2 + 1.0) - c12 * c12
        Mi = ((m / prm.M2 + 1.0) / det, -c12 / det), (-c12 / det, (m / prm.M1 + 1.0) / det)
        k1, k2 = m * prm.L1 * float(om1 @ om1), m * prm.L2 * float(om2 @ om2)
        Tc = (Mi[0][0] * k1 + Mi[0][1] * k2, Mi[1][0] * k1 + Mi[1][1] * k2)
        nl = (n1.tolist(), n2.tolist())
        a1, a2 = m / prm.M1, m / prm.M2
        Tu = [[Mi[j][0] * a1 * x for x in nl[0]] + [Mi[j][1] * a2 * x for x in nl[1]] for j in (0, 1)]
        Ms, Ls = (prm.M1, prm.M2), (prm.L1, prm.L2)
        c_out = list(rows(drift))
        J = [[0.0] * 6 for _ in range(4)]
        for i, ni in enumerate((n1, n2)):
            j = 1 - i
            for e in _tangent_basis(ni):      # omega_i' along e: two directions per cable
                dvec = [0.0] * 12
                dvec[6 + 3 * i:9 + 3 * i] = e.tolist()
                q = rows(d_outputs(dvec)[1])
                r = (cross(e, ni) / Ls[i]).tolist()
                rn = (r[0] * nl[j][0] + r[1] * nl[j][1] + r[2] * nl[j][2]) / m
                srow = [-rn * x for x in Tu[j]]
                for k in range(3):
                    srow[3 * i + k] += r[k] / Ms[i]
                kk = rn * Tc[j]
                for row, qr in zip(J, q):
                    for col in range(6):
                        row[col] += qr * srow[col]
                c_out = [c - qr * kk for c, qr in zip(c_out, q)]
        # the targets
        ref = self.trajectory.sample(t)
        g = self._g_e3 + ref.acc
        self.tps.check_gravity(g)
        out = self.tps.control(p - ref.pos, v - ref.vel, n, omega, g, ref.jerk, ref.snap, check=False)
        th_s, dth_s, ddth_s = self.cable_angle(t)
        wp_s, dwp_s, _ = self.rotation_rate(t)
        theta = math.acos(max(-1.0, min(1.0, c12)))
        th_e, om_e = theta - th_s, om_theta - dth_s
        tau_theta = ddth_s - self.k_omega_theta * om_e - self.k_theta * math.sin(th_e)   # (2.7.54)
        tau_psi = dwp_s - self.k_omega_psi * (om_psi - wp_s)                            # (2.7.55)
        T_load = out.T
        t0, t1, t2 = out.tau.tolist()
        A = np.array((Tu[0], Tu[1], *J))
        b = np.array((m * T_load * w1 / normN - Tc[0], m * T_load * w2 / normN - Tc[1],
                      f0 * t0 + f1 * t1 + f2 * t2 - c_out[0], h0 * t0 + h1 * t1 + h2 * t2 - c_out[1],
                      tau_theta - c_out[2], tau_psi - c_out[3]))
        U = np.linalg.solve(A, b)
        return TwoQuadLoadCommand(
            force1_world=U[:3], force2_world=U[3:], tensions=(m * T_load * w1 / normN, m * T_load * w2 / normN),
            cable_angle=theta, cable_angle_reference=th_s, rotation_rate=om_psi, lyapunov=out.V,
            lyapunov_rate=out.W, position_error=p - ref.pos, reference=ref.pos, direction=n,
            singular_margin=margin, yaw_reference=float(ref.yaw[0]), tps=out)
