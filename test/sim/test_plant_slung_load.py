"""The hybrid slung-load plant: constraint, energy, pendulum frequency, slack and re-tension,
the attitude inner-loop model (2.5.26), pushes."""
import math

import numpy as np
import pytest

from tps_control.slung_load import SlungLoadParams
from tps_sim_bridge.plant.slung_load import Push, SlungLoadPlant, SlungLoadState

PRM = SlungLoadParams(M=1.442, m=0.144, L=0.5)
E3 = np.array((0.0, 0.0, 1.0))
HOVER = (PRM.M + PRM.m) * PRM.gravity * E3


def swinging(angle=0.3, **kw):
    s = SlungLoadState.hanging((0, 0, 0), PRM.L)
    s.p = s.P - PRM.L * np.array((math.sin(angle), 0.0, math.cos(angle)))
    return SlungLoadPlant(PRM, s, **kw)


def test_constraint_and_energy_under_a_constant_force():
    """A constant force f is conservative (potential -f^T P): E - f^T P is conserved."""
    plant = swinging(0.4)
    f = HOVER + np.array((0.3, -0.2, 0.0))
    E0 = plant.energy() - f @ plant.state.P
    for _ in range(5000):
        plant.step(1e-3, f)
        assert abs(np.linalg.norm(plant.state.P - plant.state.p) - PRM.L) < 1e-12
        assert abs((plant.state.P - plant.state.p) @ (plant.state.V - plant.state.v)) < 1e-12
    assert plant.taut
    assert math.isclose(plant.energy() - f @ plant.state.P, E0, rel_tol=0, abs_tol=1e-7 * abs(E0))


def test_hanging_load_pendulum_frequency():
    """Vehicle free horizontally under (M + m) g e3: small swings at omega^2 = (g/L)(1 + m/M)."""
    plant = swinging(0.01)
    xs, ts = [], []
    for k in range(8000):
        plant.step(1e-3, HOVER)
        xs.append(plant.state.p[0] - plant.state.P[0])
        ts.append(plant.t)
    xs, ts = np.array(xs), np.array(ts)
    up = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]  # upward zero crossings, interpolated
    tz = ts[up] - xs[up] * (ts[up + 1] - ts[up]) / (xs[up + 1] - xs[up])
    period = np.mean(np.diff(tz))
    expected = 2 * math.pi / math.sqrt(PRM.gravity / PRM.L * (1 + PRM.m / PRM.M))
    assert math.isclose(period, expected, rel_tol=1e-3), (period, expected)


def test_slack_free_fall_and_inelastic_retension():
    """Load released 0.3 m above the hovering vehicle: free fall, then the cable snaps taut
    below; momentum is kept across the event and energy drops by mu v_r^2 / 2."""
    s = SlungLoadState.hanging((0, 0, 0), PRM.L)
    s.p = s.P + 0.3 * E3  # above the vehicle, cable slack
    plant = SlungLoadPlant(PRM, s)
    f = PRM.M * PRM.gravity * E3  # holds the vehicle, not the load
    assert not plant.taut
    momentum = lambda: PRM.M * plant.state.V + PRM.m * plant.state.v  # noqa: E731
    t_fall = math.sqrt(2 * 0.8 / PRM.gravity)  # falls 0.3 + 0.5 m before the cable stops it
    while not plant.taut:
        before = (momentum(), plant.energy(), plant.state.v.copy())
        plant.step(1e-4, f)
    assert plant.retensions == 1
    assert abs(plant.t - t_fall) < 2e-4
    # the vehicle's force is unbalanced by the load only after the snap: check the event itself
    assert np.allclose(momentum(), before[0] + (f - (PRM.M + PRM.m) * PRM.gravity * E3) * 1e-4, atol=1e-9)
    mu = PRM.M * PRM.m / (PRM.M + PRM.m)
    v_r = abs(before[2][2])
    assert math.isclose(before[1] - plant.energy(), 0.5 * mu * v_r**2, rel_tol=2e-3)
    assert abs(np.linalg.norm(plant.state.P - plant.state.p) - PRM.L) < 1e-12


def test_attitude_loop_model_converges_like_example_1_3_2():
    """(2.5.26) with u fixed: V = 1 - r^T u/|u| obeys V' = -k V (2 - V), i.e.
    V(t) = 2 V0 / (V0 + (2 - V0) exp(2 k t))."""
    k = 1 / 0.6
    s = SlungLoadState.hanging((0, 0, 0), PRM.L)
    s.r = np.array((math.sin(1.0), 0.0, math.cos(1.0)))
    plant = SlungLoadPlant(PRM, s, k_theta_bar=k)
    V0 = 1 - math.cos(1.0)
    for _ in range(1000):
        plant.step(1e-3, HOVER)
    V = 1 - plant.state.r @ E3
    assert math.isclose(V, 2 * V0 / (V0 + (2 - V0) * math.exp(2 * k * 1.0)), rel_tol=1e-6)


def test_disturbance_adds_along_the_thrust_direction():
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L), disturbance=0.2)
    plant.advance(1.0, HOVER)
    # whole system accelerates up by b / (M + m)
    assert math.isclose(plant.state.p[2], 0.5 * 0.2 / (PRM.M + PRM.m), rel_tol=1e-9)


def test_pushes_change_momentum_by_the_impulse():
    J = np.array((0.05, 0.0, 0.0))
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L), pushes=[Push(0.5, "load", tuple(J))])
    plant.advance(1.0, HOVER)
    momentum = PRM.M * plant.state.V + PRM.m * plant.state.v
    assert np.allclose(momentum, J, atol=1e-9)
    with pytest.raises(ValueError, match="body"):
        Push(1.0, "cable", (0, 0, 0))


def test_nan_force_is_refused():
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L))
    with pytest.raises(ValueError, match="force"):
        plant.step(1e-3, np.array((np.nan, 0, 0)))
