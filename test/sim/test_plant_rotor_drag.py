"""Rotor drag (plant.aero): the force against closed forms, the same on the in-process plant,
the thesis-model backend and MuJoCo, and with the wind's air velocity."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from support.plant_helpers import G, M, PRM
from tps_sim_bridge.plant.aero import IRIS_ROTOR_DRAG, rotor_drag_accel
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.realism import RealismParams, RotorDragParams, VehicleRealism, Wind

D = (0.3, 0.2, 0.1)


def test_at_hover_thrust_it_is_the_linear_drag_matrix_model():
    """s = 1: a = -R diag(d) R^T v (Faessler et al.); the horizontal part scales with s, the
    vertical one does not."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        v = rng.normal(size=3)
        a = np.array(rotor_drag_accel(R.tolist(), v.tolist(), 1.0, D))
        assert np.allclose(a, -R @ np.diag(D) @ R.T @ v, atol=1e-14)
        s = rng.uniform(0.5, 2.0)
        a_s = R.T @ np.array(rotor_drag_accel(R.tolist(), v.tolist(), s, D))
        vb = R.T @ v
        assert np.allclose(a_s, (-s * D[0] * vb[0], -s * D[1] * vb[1], -D[2] * vb[2]), atol=1e-14)


def level_glide(make_real, v0, seconds=2.0, dt=1e-3):
    """A level vehicle at hover thrust gliding at v0: v_h(t) = v0 exp(-d_h t) per axis."""
    real = make_real(QuadrotorState(p=np.array((0.0, 0.0, 50.0)), v=np.array(v0, float)))
    for _ in range(int(round(seconds / dt))):
        real.step(dt, M * G, np.zeros(3))
    return real.state.v if isinstance(real, QuadrotorPlant) else real.vehicle().v


@pytest.mark.parametrize("engine", ["plant", "model", "mujoco"])
def test_a_level_glide_decays_as_the_closed_form_on_every_engine(engine):
    """In-process plant (drag inside the RK4 field), and both SIL backends (drag from the
    realism chain): the same exponential decay of the horizontal velocity."""
    v0 = (1.5, -1.0, 0.0)
    if engine == "plant":
        def make(st):
            return QuadrotorPlant(QuadrotorPlantParams(rotor_drag=D), st)
    else:
        def make(st):
            backend = make_backend(engine, "quadrotor", params=PRM, state=st)
            return VehicleRealism(backend, RealismParams(rotor_drag=RotorDragParams(D, M)))
    v = level_glide(make, v0)
    expected = (v0[0] * math.exp(-D[0] * 2.0), v0[1] * math.exp(-D[1] * 2.0))
    tol = 1e-6 if engine == "plant" else 2e-3   # RK4 inside vs one impulse per 1 ms step
    assert v[0] == pytest.approx(expected[0], rel=tol) and v[1] == pytest.approx(expected[1], rel=tol)
    assert abs(v[2]) < 1e-6 * (1 if engine != "mujoco" else 1e3)


def test_wind_sets_the_air_velocity_the_rotors_see():
    """A vehicle at rest in a 2 m/s wind without body drag (c = 0) is pushed to the wind speed
    by rotor drag alone: v(t) = w (1 - exp(-d_x t))."""
    w = (2.0, 0.0, 0.0)
    backend = make_backend("model", "quadrotor", params=PRM,
                           state=QuadrotorState(p=np.array((0.0, 0.0, 50.0))))
    real = VehicleRealism(backend, RealismParams(wind=Wind(mean=w), rotor_drag=RotorDragParams(D, M)))
    for _ in range(2000):
        real.step(1e-3, M * G, np.zeros(3))
    assert real.vehicle().v[0] == pytest.approx(2.0 * (1 - math.exp(-D[0] * 2.0)), rel=2e-3)


def test_no_drag_on_the_ground_and_bad_coefficients_are_named():
    backend = make_backend("model", "quadrotor", params=PRM)
    real = VehicleRealism(backend, RealismParams(wind=Wind(mean=(5.0, 0, 0)),
                                                 rotor_drag=RotorDragParams(IRIS_ROTOR_DRAG, M)))
    for _ in range(100):
        real.step(1e-3, 0.5 * M * G, np.zeros(3))
    assert np.array_equal(real.vehicle().v, np.zeros(3))
    with pytest.raises(ValueError, match="rotor_drag"):
        RotorDragParams((0.1, -0.1, 0.0), M)
    with pytest.raises(ValueError, match="rotor_drag"):
        QuadrotorPlantParams(rotor_drag=(0.1, 0.1))
