"""Frame conversions of mocap_ingest against hand-derived known truth."""
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3, is_rotation, quat_to_rot, rot_to_quat
from tps_sim_bridge.mocap.frames import (BodyOffset, WorldTransform, continuous_quat,
                                         log_so3, project_to_so3, rpy_to_rot, up_axis_rotation)

E = np.eye(3)


def test_rpy_is_fixed_axis_roll_then_pitch_then_yaw():
    r, p, y = 0.3, -0.2, 1.1
    expected = exp_so3(y * E[2]) @ exp_so3(p * E[1]) @ exp_so3(r * E[0])
    np.testing.assert_allclose(rpy_to_rot(r, p, y), expected, atol=1e-14)


def test_y_up_world_maps_mocap_y_to_enu_up():
    R = up_axis_rotation('y')
    assert is_rotation(R)
    # a Y-up system: +y is up, +x is the ENU x axis, +z points to -y (ENU)
    np.testing.assert_allclose(R @ E[1], E[2])
    np.testing.assert_allclose(R @ E[0], E[0])
    np.testing.assert_allclose(R @ E[2], -E[1])
    wt = WorldTransform.from_params('y')
    p, _ = wt.apply(np.array((1.0, 2.0, 3.0)), E)
    np.testing.assert_allclose(p, (1.0, -3.0, 2.0))


def test_z_up_with_yaw_and_offset():
    # mocap x axis points to ENU north (+y): yaw of the mocap frame = +90 deg
    wt = WorldTransform.from_params('z', (0.0, 0.0, math.pi / 2), (10.0, 0.0, -1.0))
    p, R = wt.apply(np.array((1.0, 0.0, 0.0)), E)
    np.testing.assert_allclose(p, (10.0, 1.0, -1.0), atol=1e-12)
    np.testing.assert_allclose(R @ E[0], E[1], atol=1e-12)   # body x (heading) now north


def test_bad_up_axis_and_offsets_raise():
    with pytest.raises(ValueError, match='up_axis'):
        up_axis_rotation('x')
    with pytest.raises(ValueError, match='world_offset'):
        WorldTransform.from_params('z', (0, 0, 0), (0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='6 finite'):
        BodyOffset.from_xyz_rpy([0.0] * 5)


def test_body_offset_lever_arm_and_rotation():
    # markers 10 cm above base_link (base_link is at z = -0.1 in the rigid-body frame),
    # rigid-body frame yawed +90 deg relative to base_link
    off = BodyOffset.from_xyz_rpy([0.0, 0.0, -0.1, 0.0, 0.0, -math.pi / 2])
    R_W_rb = exp_so3(np.array((math.pi / 2, 0.0, 0.0)))   # rolled 90 deg: rb z -> -world y
    p, R = off.apply(np.array((1.0, 2.0, 3.0)), R_W_rb)
    np.testing.assert_allclose(p, (1.0, 2.1, 3.0), atol=1e-12)
    np.testing.assert_allclose(R, R_W_rb @ exp_so3(np.array((0.0, 0.0, -math.pi / 2))),
                               atol=1e-12)


def test_y_up_body_offset_recipe_gives_flu():
    # documented recipe: Y-up system, rb aligned with the mocap axes -> roll = -pi/2
    wt = WorldTransform.from_params('y')
    off = BodyOffset.from_xyz_rpy([0, 0, 0, -math.pi / 2, 0, 0])
    _, R = off.apply(*wt.apply(np.zeros(3), E))
    np.testing.assert_allclose(R, E, atol=1e-12)


@pytest.mark.parametrize('phi', [(0.0, 0.0, 0.0), (1e-9, -2e-9, 3e-9), (0.3, -0.4, 0.5),
                                 (0.0, 0.0, math.pi - 1e-6), (2.0, 1.0, -0.5)])
def test_log_inverts_exp(phi):
    phi = np.array(phi)
    np.testing.assert_allclose(log_so3(exp_so3(phi)), phi, atol=1e-9)


def test_project_to_so3_recovers_a_perturbed_rotation():
    R = exp_so3(np.array((0.2, -0.1, 0.7)))
    noisy = R + 1e-4 * np.array(((1, -2, 0.5), (0.3, 1, -1), (2, 0, -0.4)))
    P = project_to_so3(noisy)
    assert is_rotation(P, 1e-12)
    assert np.max(np.abs(P - R)) < 5e-4


def test_quaternion_sign_continuity_through_w_zero():
    # yaw sweeping through 180 deg: rot_to_quat flips sign (w >= 0), continuity must not
    prev = None
    qs = []
    for yaw in np.linspace(3.0, 3.3, 31):
        q = continuous_quat(rot_to_quat(exp_so3(np.array((0.0, 0.0, yaw)))), prev)
        qs.append(q)
        prev = q
    qs = np.array(qs)
    assert np.all(np.sum(qs[1:] * qs[:-1], axis=1) > 0.99)      # no flips
    for q, yaw in zip(qs, np.linspace(3.0, 3.3, 31)):           # still the same rotations
        np.testing.assert_allclose(quat_to_rot(q), exp_so3(np.array((0, 0, yaw))), atol=1e-12)
