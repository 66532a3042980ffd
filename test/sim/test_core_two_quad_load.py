"""Section 2.7 in process: the two-quadrotor model keeps both cables (the tension (2.7.11)
with its restored term), the law reproduces the equilibrium (2.7.21)-(2.7.25), the closed
loop is the decoupled field (2.7.50)-(2.7.53) (finite differences along the model), and
Fig 2.26 and the unequal case converge with T1/T2 = w1/w2."""
import math

import numpy as np
import pytest

from tps_control import ControllerDomainError, ControllerInputError, trajectories as tr
from tps_control.two_quad_load import TwoQuadLoadController, TwoQuadLoadParams, _outputs, cable_state, tensions
from tps_sim_bridge.plant.two_quad_point import TwoQuadPointModel, field_of
from tps_sim_bridge.sil.closed_loop import fly_two_quad_load

E3 = np.array((0.0, 0.0, 1.0))
FIG_2_26 = TwoQuadLoadParams(M1=1.442, M2=1.442, m=1.1, L1=1.2, L2=1.2, w1=0.5, w2=0.5)
UNEQUAL = TwoQuadLoadParams(M1=1.4, M2=2.0, m=0.5, L1=0.5, L2=0.7, w1=0.4, w2=0.6)


def q(theta_deg, psi_deg):
    """The cable direction of 2.7.6's initial condition. The extraction prints
    q = -(sin th cos psi, sin th sin psi, cos th), which would put both vehicles below the load
    with the cables pushing; read without the sign (vehicles above, cables taut: tested)."""
    th, ps = math.radians(theta_deg), math.radians(psi_deg)
    return np.array((math.sin(th) * math.cos(ps), math.sin(th) * math.sin(ps), math.cos(th)))


def start(prm, p0=(0.0, 0.0, 0.0)):
    """z(0) = (p0, 0, p0 + L1 q(40, 40), 0, p0 + L2 q(-40, 40), 0) (2.7.6): 80 deg between the cables."""
    p0 = np.asarray(p0, float)
    return np.concatenate((p0, np.zeros(3), p0 + prm.L1 * q(40, 40), np.zeros(3), p0 + prm.L2 * q(-40, 40),
                           np.zeros(3)))


class UnequalReference(tr.Trajectory):
    """p_star = (2 cos(pi t/5), 2 sin(pi t/5), 0.5 + 0.3 sin(pi t/2.5)), derivatives to 4."""

    def _position(self, t):
        w, u = math.pi / 5, math.pi / 2.5
        c, s = math.cos(w * t), math.sin(w * t)
        turns = ((c, s), (-s, c), (-c, -s), (s, -c), (c, s))
        z = (math.sin(u * t), math.cos(u * t), -math.sin(u * t), -math.cos(u * t), math.sin(u * t))
        d = np.array([(2 * w**k * a, 2 * w**k * b, 0.3 * u**k * zk) for k, ((a, b), zk) in enumerate(zip(turns, z))])
        d[0, 2] += 0.5
        return d


def random_state(rng, prm, spread=0.6):
    p, v = rng.normal(size=3), rng.normal(size=3) * 0.5
    out = [p, v]
    for L in (prm.L1, prm.L2):
        n = E3 + spread * rng.normal(size=3)
        n /= np.linalg.norm(n)
        w = np.cross(n, rng.normal(size=3))
        out += [p + L * n, v + L * np.cross(w, n)]
    return np.concatenate(out)


def test_the_tensions_keep_both_cables_2_7_11():
    """f_z in T_z Omega_z: d^2/dt^2 |P_i - p|^2 = 0 for any inputs with T of (2.7.11) read
    with m L_i |omega_i|^2; the printed m L_i |V_i - v|^2 breaks it."""
    rng = np.random.default_rng(1)
    prm = UNEQUAL
    for _ in range(30):
        y = random_state(rng, prm)
        U1, U2 = rng.normal(size=3) * 10, rng.normal(size=3) * 10
        f, T = field_of(prm, y, U1, U2)
        p, v, P1, V1, P2, V2 = (y[3 * k:3 * k + 3] for k in range(6))
        a, A1, A2 = f[3:6], f[9:12], f[15:18]
        for P, V, A in ((P1, V1, A1), (P2, V2, A2)):
            assert abs((A - a) @ (P - p) + (V - v) @ (V - v)) < 1e-9
        n1, w1, n2, w2 = cable_state(P1, V1, P2, V2, p, v, prm.L1, prm.L2)
        printed = np.linalg.solve(np.array(((prm.m / prm.M1 + 1, n1 @ n2), (n1 @ n2, prm.m / prm.M2 + 1))),
                                  (prm.m / prm.M1 * n1 @ U1 + prm.m * prm.L1 * (V1 - v) @ (V1 - v),
                                   prm.m / prm.M2 * n2 @ U2 + prm.m * prm.L2 * (V2 - v) @ (V2 - v)))
        assert not np.allclose(printed, T, atol=1e-3) or np.allclose(V1 - v, 0, atol=1e-3)


@pytest.mark.parametrize("prm, theta_bar_deg", [(FIG_2_26, 30.0), (UNEQUAL, 50.0)])
def test_the_law_at_the_equilibrium_gives_2_7_25(prm, theta_bar_deg):
    """z_bar of (2.7.21)-(2.7.24) with theta_bar = theta_star and p_star = p_bar: zero errors,
    so U_i = M_i g e3 + T_bar_i n_bar_i with T_bar of (2.7.25), and T1/T2 = w1/w2."""
    g, m = prm.gravity, prm.m
    th = math.radians(theta_bar_deg)
    # w1 sin th1 = w2 sin th2, th1 + th2 = th  =>  tan th1 = w2 sin th / (w1 + w2 cos th)
    th1 = math.atan2(prm.w2 * math.sin(th), prm.w1 + prm.w2 * math.cos(th))
    th2 = th - th1
    n1 = np.array((math.sin(-th1), 0.0, math.cos(-th1)))
    n2 = np.array((math.sin(th2), 0.0, math.cos(th2)))
    p_bar = np.array((0.3, -0.2, 1.0))
    T_bar = m * g * np.array((math.sin(th2), math.sin(th1))) / math.sin(th)
    ctl = TwoQuadLoadController(prm, tr.Hover(p_bar), cable_angle=th)
    z = np.zeros(3)
    c = ctl.update(0.0, p_bar, z, p_bar + prm.L1 * n1, z, p_bar + prm.L2 * n2, z)
    assert np.allclose(c.force1_world, prm.M1 * g * E3 + T_bar[0] * n1, atol=1e-9)
    assert np.allclose(c.force2_world, prm.M2 * g * E3 + T_bar[1] * n2, atol=1e-9)
    assert np.allclose(c.tensions, T_bar, atol=1e-9) and c.tensions[0] / c.tensions[1] == pytest.approx(prm.w1 / prm.w2)
    f, _ = field_of(prm, np.concatenate((p_bar, z, p_bar + prm.L1 * n1, z, p_bar + prm.L2 * n2, z)),
                    c.force1_world, c.force2_world)
    assert np.max(np.abs(f)) < 1e-9                           # f_z(z_bar, u_bar) = 0


def _flow(prm, y, U1, U2, h, steps=20):
    """The model from y with U held, integrated h forward and backward (RK4, no projection)."""
    def go(dt):
        x = y.copy()
        for _ in range(steps):
            k1 = field_of(prm, x, U1, U2)[0]
            k2 = field_of(prm, x + 0.5 * dt * k1, U1, U2)[0]
            k3 = field_of(prm, x + 0.5 * dt * k2, U1, U2)[0]
            k4 = field_of(prm, x + dt * k3, U1, U2)[0]
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
    return go(-h / steps), go(h / steps)


def _angles(prm, y):
    p, v, P1, V1, P2, V2 = (y[3 * k:3 * k + 3] for k in range(6))
    n1, w1, n2, w2 = cable_state(P1, V1, P2, V2, p, v, prm.L1, prm.L2)
    N = prm.w1 * n1 + prm.w2 * n2
    out = [complex(c).real for c in _outputs(np.concatenate((n1, n2, w1, w2)).tolist(), prm.w1, prm.w2)]
    return N / np.linalg.norm(N), math.acos(n1 @ n2), out[4]


@pytest.mark.parametrize("prm", [FIG_2_26, UNEQUAL])
def test_the_closed_loop_is_the_decoupled_field_2_7_50(prm):
    """At random states, with U = the law: the load's acceleration is T n - g e3 exactly
    (2.7.51), and along the model (central differences, U held) omega' = n x n'' = Pi(n) tau
    (2.7.51), theta'' = tau_theta (2.7.52 as resolved) and omega_psi' = tau_psi (2.7.53)."""
    rng = np.random.default_rng(5)
    ctl = TwoQuadLoadController(prm, UnequalReference(), cable_angle=math.radians(40), rotation_rate=0.3,
                                k_omega_theta=6.0, k_theta=4.0, k_omega_psi=1.0)
    checked = 0
    while checked < 6:
        y = random_state(rng, prm)
        t = rng.uniform(0, 10)
        try:
            c = ctl.update(t, *(y[3 * k:3 * k + 3] for k in range(6)))
        except ControllerDomainError:
            continue
        f, T = field_of(prm, y, c.force1_world, c.force2_world)
        n, theta, w_psi = _angles(prm, y)
        assert np.allclose(f[3:6], c.tps.T * n - prm.gravity * E3, atol=1e-9)
        assert np.allclose(T, c.tensions, atol=1e-9)
        def derivatives(h):    # central differences along the model, U held
            ym, yp = _flow(prm, y, c.force1_world, c.force2_world, h)
            (nm, thm, wm), (np_, thp, wp) = _angles(prm, ym), _angles(prm, yp)
            return np.concatenate((np.cross(n, (np_ - 2 * n + nm) / h**2), [(thp - thm) / (2 * h),
                                   (thp - 2 * theta + thm) / h**2, (wp - wm) / (2 * h)]))
        d1, d2 = derivatives(1e-3), derivatives(5e-4)
        d = (4 * d2 - d1) / 3                                    # Richardson: O(h^4)
        tau = c.tps.tau
        assert np.allclose(d[:3], tau - (tau @ n) * n, atol=1e-7)          # omega' = n x n''
        tau_theta = -6.0 * d[3] - 4.0 * math.sin(theta - math.radians(40))  # theta_star' = 0
        assert d[4] == pytest.approx(tau_theta, abs=1e-7)
        assert d[5] == pytest.approx(-1.0 * (w_psi - 0.3), abs=1e-7)
        checked += 1


@pytest.fixture(scope="module")
def fig_2_26():
    ctl = TwoQuadLoadController(FIG_2_26, tr.Circle(center=(0.0, 0.0, 1.0), radius=1.0, period=4 * math.pi),
                                cable_angle=math.radians(30.0))
    model = TwoQuadPointModel(FIG_2_26, start(FIG_2_26))
    return fly_two_quad_load(ctl, model, 30.0, control_rate=None, physics_step=4e-3, log_every=5)


def test_fig_2_26_load_error_to_zero_and_cable_angle_to_30_deg(fig_2_26):
    log = fig_2_26
    err = np.linalg.norm(log.position_error, axis=1)
    theta = np.degrees(log.command_field("cable_angle"))
    after = lambda t: log.t >= t     # noqa: E731
    assert err[0] == pytest.approx(math.sqrt(2.0)) and theta[0] == pytest.approx(80.0)
    assert err[after(15)].max() < 0.01 and err[after(25)].max() < 1e-3
    assert np.abs(theta[after(10)] - 30.0).max() < 0.05 and np.abs(theta[after(25)] - 30.0).max() < 1e-4
    V = log.command_field("lyapunov")
    assert np.all(np.diff(V) <= 1e-9 * V[:-1] + 1e-12)            # the load's TPS: V_x' = -W_x <= 0
    T = np.array([field_of(FIG_2_26, y, c.force1_world, c.force2_world)[1] for y, c in zip(log.y, log.commands)])
    assert T.min() > 0 and np.allclose(T[:, 0], T[:, 1], rtol=1e-9)   # w = (1/2, 1/2): equal shares
    print(f"Fig 2.26: load error {err[0]:.2f} -> {err[-1]:.1e} m, cable angle {theta[0]:.0f} -> {theta[-1]:.5f} "
          f"deg, tensions {T[-1].round(3)} N")


def test_fig_2_26_angle_and_rotation_follow_their_own_odes(fig_2_26):
    """(2.7.52)/(2.7.54) and (2.7.53)/(2.7.55) decoupled: theta_e(t) is the solution of
    theta_e'' = -6 theta_e' - 4 sin theta_e from the flight's initial theta_e, theta_e' (RK4
    apart), and omega_psi(t) = omega_psi(0) e^(-t) -- whatever the load does meanwhile."""
    log = fig_2_26
    th = log.command_field("cable_angle") - math.radians(30.0)
    x, dt, ref = np.array((th[0], 0.0)), 1e-3, [th[0]]
    f = lambda s: np.array((s[1], -6.0 * s[1] - 4.0 * math.sin(s[0])))   # noqa: E731
    for t_prev, t_next in zip(log.t[:-1], log.t[1:]):
        steps = int(round((t_next - t_prev) / dt))
        for _ in range(steps):
            k1 = f(x)
            k2 = f(x + dt / 2 * k1)
            k3 = f(x + dt / 2 * k2)
            k4 = f(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ref.append(x[0])
    assert np.max(np.abs(np.array(ref) - th)) < 1e-6
    w_psi = log.command_field("rotation_rate")
    assert np.max(np.abs(w_psi - w_psi[0] * np.exp(-log.t))) < 1e-6


def test_the_unequal_case_converges_with_tensions_in_the_weights_ratio():
    """m = 0.5, M = (1.4, 2.0), L = (0.5, 0.7), w = (0.4, 0.6), the load on a 2 m circle with a
    vertical wave: tracked, and T1/T2 = w1/w2 = 2/3 in the model's own tensions all along (the law
    sets T_i = m T w_i/|N|; at rest the equilibrium test checks (2.7.25) itself)."""
    ctl = TwoQuadLoadController(UNEQUAL, UnequalReference(), cable_angle=math.radians(30.0))
    model = TwoQuadPointModel(UNEQUAL, start(UNEQUAL))
    log = fly_two_quad_load(ctl, model, 30.0, control_rate=None, physics_step=4e-3, log_every=5)
    err = np.linalg.norm(log.position_error, axis=1)
    theta = np.degrees(log.command_field("cable_angle"))
    assert err[log.t >= 25].max() < 5e-3 and np.abs(theta[log.t >= 25] - 30.0).max() < 0.01
    T = np.array([field_of(UNEQUAL, y, c.force1_world, c.force2_world)[1] for y, c in zip(log.y, log.commands)])
    assert T.min() > 0 and np.allclose(T[:, 0] / T[:, 1], 0.4 / 0.6, rtol=1e-9)
    print(f"unequal: error {err[0]:.2f} -> {err[-1]:.1e} m, T1/T2 = {T[-1, 0] / T[-1, 1]:.9f} (w1/w2 = 2/3; at "
          "rest: test_the_law_at_the_equilibrium_gives_2_7_25)")


def test_singular_set_and_bad_input_are_reported():
    prm = FIG_2_26
    ctl = TwoQuadLoadController(prm, tr.Hover((0, 0, 1)))
    z = np.zeros(3)
    p = np.array((0.0, 0.0, 1.0))
    n1 = q(1.0, 0.0)                                   # cables 2 deg apart: near n1^T n2 = 1
    with pytest.raises(ControllerDomainError, match="2.7.17"):
        ctl.update(0.0, p, z, p + prm.L1 * n1, z, p + prm.L2 * q(-1.0, 0.0), z)
    with pytest.raises(ControllerInputError, match="cable 2"):
        ctl.update(0.0, p, z, p + prm.L1 * q(20, 0), z, p + 1.5 * q(-20, 0), z)
    with pytest.raises(ValueError, match="w1 \\+ w2"):
        TwoQuadLoadParams(M1=1, M2=1, m=1, L1=1, L2=1, w1=0.5, w2=0.6)
