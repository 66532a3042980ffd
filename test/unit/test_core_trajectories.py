"""Reference trajectories: exact derivatives to 4th order, C4 waypoint joins, spec errors."""
import math

import numpy as np
import pytest

from tps_control import TrajectoryError, trajectories as tr

CASES = {
    "hover": tr.Hover((1.0, -2.0, 1.5), yaw=0.3),
    "circle": tr.Circle(center=(0, 0, 1), radius=1.0, period=10.0, yaw_rate=0.1),
    "ellipse_ramp": tr.Circle(center=(0, 0, 1), radius=(2.0, 0.5), period=8.0, ramp_time=1.0),
    "clockwise": tr.Circle(radius=0.7, period=-6.0, phase=0.4),
    "lemniscate": tr.Lemniscate(size=1.5, period=12.0, yaw=-1.0),
    "square": tr.Waypoints([(0, 0, 1), (1.2, 0, 1), (1.2, 1.2, 1), (0, 1.2, 1)], durations=10.0, loop=True),
    "waypoints_yaw": tr.Waypoints([(0, 0, 1), (1, 2, 2), (3, 1, 1)], durations=[4.0, 6.0], yaws=[0, 1.0, -0.5]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_derivatives_against_finite_differences(name):
    traj, h = CASES[name], 1e-5
    for t in np.linspace(0.05, 39.7, 23):
        d = traj.sample(t).derivs
        fd = (traj.sample(t + h).derivs - traj.sample(t - h).derivs) / (2 * h)
        scale = 1 + np.abs(d).max()
        assert np.allclose(fd[:4], d[1:], atol=2e-5 * scale), (t, fd[:4] - d[1:])
        y, yp, ym = traj.sample(t).yaw, traj.sample(t + h).yaw, traj.sample(t - h).yaw
        assert np.allclose((yp - ym)[:2] / (2 * h), y[1:], atol=1e-6)


def test_circle_geometry():
    c = tr.Circle(center=(1, 2, 3), radius=0.5, period=4.0)
    for t in np.linspace(0, 8, 17):
        s = c.sample(t)
        assert math.isclose(np.linalg.norm(s.pos[:2] - (1, 2)), 0.5, rel_tol=1e-12)
        assert math.isclose(np.linalg.norm(s.vel), 0.5 * 2 * math.pi / 4.0, rel_tol=1e-12)
        assert math.isclose(np.linalg.norm(s.acc), 0.5 * (2 * math.pi / 4.0) ** 2, rel_tol=1e-12)
    assert np.allclose(c.sample(0).pos, c.sample(4.0).pos)


def test_ramp_starts_at_the_centre():
    """A(t) = 1 - exp(-t/tau): p(0) = centre, p'(0) = A'(0) r_x e1 = (r_x / tau) e1."""
    s = CASES["ellipse_ramp"].sample(0.0)
    assert np.allclose(s.pos, (0, 0, 1)) and np.allclose(s.vel, (2.0, 0.0, 0.0))


def test_waypoints_are_C4_and_rest_at_each_point():
    sq = CASES["square"]
    for k, t in enumerate(sq.starts):
        left, right = sq.sample(t - 1e-9).derivs, sq.sample(t + 1e-9).derivs
        assert np.allclose(left, right, atol=1e-6)
        assert np.allclose(sq.sample(t).derivs[1:], 0.0, atol=1e-12)
        assert np.allclose(sq.sample(t).pos, sq.points[k % 4])
    assert math.isclose(sq.period, 40.0)
    assert np.allclose(sq.sample(45.0).pos, sq.sample(5.0).pos)  # loops


def test_waypoints_without_loop_hold_the_ends():
    w = CASES["waypoints_yaw"]
    assert np.allclose(w.sample(-3).pos, (0, 0, 1)) and np.allclose(w.sample(50).pos, (3, 1, 1))
    assert math.isclose(w.sample(50).yaw[0], -0.5)


def test_one_duration_in_a_list_applies_to_every_segment():
    """The node's trajectory.durations is a double array: [10.0] means 10 s per segment."""
    pts = [(0, 0, 0.5), (1.2, 1.2, 0.5), (1.2, -1.2, 0.5), (0, 0, 0.5)]
    one, each = tr.Waypoints(pts, durations=[10.0]), tr.Waypoints(pts, durations=[10.0] * 3)
    assert list(one.durations) == [10.0, 10.0, 10.0]
    for t in (3.0, 17.0, 29.0):
        assert np.array_equal(one.sample(t).pos, each.sample(t).pos)


@pytest.mark.parametrize("spec, match", [
    ({"type": "spiral"}, "unknown trajectory type"),
    ({"radius": 1.0}, "type"),
    ({"type": "circle", "radius": -1.0}, "radius"),
    ({"type": "circle", "radius": "big"}, "radius"),
    ({"type": "circle", "period": 0.0}, "period"),
    ({"type": "circle", "center": (0, float("nan"), 1)}, "center"),
    ({"type": "circle", "colour": "red"}, "bad fields"),
    ({"type": "hover", "position": (1, 2)}, "position"),
    ({"type": "lemniscate", "size": 0.0}, "size"),
    ({"type": "waypoints", "points": [(0, 0, 1)], "durations": 1.0}, "at least 2"),
    ({"type": "waypoints", "points": [(0, 0, 1), (1, 0, 1)], "durations": [1.0, 2.0]}, "durations"),
    ({"type": "waypoints", "points": [(0, 0, 1), (1, 0, 1)], "durations": -1.0}, r"durations\[0\]"),
])
def test_bad_specs_are_clear_errors(spec, match):
    with pytest.raises(TrajectoryError, match=match):
        tr.from_spec(spec)


def test_spec_builds_the_same_trajectory():
    a = tr.from_spec({"type": "circle", "center": [0, 0, 1], "radius": 1.0, "period": 10.0})
    b = tr.Circle(center=(0, 0, 1), radius=1.0, period=10.0)
    assert np.array_equal(a.sample(3.3).derivs, b.sample(3.3).derivs)
    with pytest.raises(TrajectoryError, match="finite"):
        a.sample(float("inf"))
