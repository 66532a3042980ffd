"""Physics backends: the model quadrotor's ground contact and the backend registry."""
import numpy as np
import pytest

from tps_control.geometry import rot_z
from tps_sim_bridge.plant.backends import QuadrotorModel, make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState


def test_rests_on_the_ground_until_thrust_exceeds_weight_then_lands_level():
    b = make_backend("model", "quadrotor")
    m, g = b.plant.params.mass, b.plant.params.gravity
    for _ in range(500):
        b.step(1e-3, 0.9 * m * g, np.zeros(3))
    assert b.on_ground and np.allclose(b.vehicle().p, 0) and np.isclose(b.t, 0.5)
    for _ in range(1000):
        b.step(1e-3, 1.2 * m * g, np.zeros(3))
    assert not b.on_ground and b.vehicle().p[2] > 0.05
    tilted = b.vehicle()
    b.plant.state.R = tilted.R @ rot_z(0.7)
    for _ in range(3000):
        b.step(1e-3, 0.5 * m * g, np.array((0.01, 0.0, 0.0)))  # falls, with a small roll torque
    s = b.vehicle()
    assert b.on_ground and s.p[2] == 0.0 and np.allclose(s.v, 0) and np.allclose(s.R[:, 2], (0, 0, 1))


def test_impulse_and_bodies():
    b = QuadrotorModel(state=QuadrotorState(p=np.array((0.0, 0.0, 2.0))), vehicle_name="uav7")
    b.apply_impulse("uav7", (0.1442, 0.0, 0.0))
    assert np.allclose(b.vehicle().v, (0.1, 0, 0))
    assert set(b.body_poses()) == {"uav7"}
    with pytest.raises(ValueError, match="unknown body"):
        b.apply_impulse("load", (1, 0, 0))


def test_registry_errors_name_the_backend():
    with pytest.raises(ValueError, match="no physics backend bullet/quadrotor"):
        make_backend("bullet", "quadrotor")
    with pytest.raises(ValueError, match="inner_loop"):
        QuadrotorModel(QuadrotorPlantParams(inner_loop="rate"))
