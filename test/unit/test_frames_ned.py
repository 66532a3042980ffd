"""ENU/FLU <-> NED/FRD: involutions, consistency of vector/rotation/quaternion maps, and
known cases worked out by hand (heading east, a right roll, climbing)."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tps_control.geometry import exp_so3, quat_to_rot, rot_to_quat
from tps_sim_bridge.mavlink import frames_ned as fn

vec = st.lists(st.floats(-100, 100, allow_nan=False), min_size=3, max_size=3).map(np.array)
rotvec = st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3).map(np.array)


@given(vec)
def test_vector_maps_are_involutions(v):
    assert np.array_equal(fn.ned_to_enu(fn.enu_to_ned(v)), v)
    assert np.array_equal(fn.frd_to_flu(fn.flu_to_frd(v)), v)


@settings(max_examples=200)
@given(rotvec, vec)
def test_rotation_map_is_consistent_with_vector_maps(phi, b):
    R = exp_so3(phi)                       # FLU -> ENU
    Rn = fn.rot_enu_flu_to_ned_frd(R)      # FRD -> NED
    assert np.allclose(Rn @ fn.flu_to_frd(b), fn.enu_to_ned(R @ b), atol=1e-9)
    assert np.allclose(fn.rot_ned_frd_to_enu_flu(Rn), R, atol=1e-12)
    assert abs(np.linalg.det(Rn) - 1.0) < 1e-9
    q = fn.quat_enu_flu_to_ned_frd(rot_to_quat(R))
    assert np.allclose(quat_to_rot(q), Rn, atol=1e-9)
    assert np.allclose(fn.from_wxyz(fn.to_wxyz(q)), q)


@given(st.floats(-1.4, 1.4), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_roundtrip(roll, pitch, yaw):
    r, p, y = fn.euler_zyx(fn.rot_from_euler_zyx(roll, pitch, yaw))
    assert np.allclose((r, p, y), (roll, pitch, yaw), atol=1e-9)


def test_known_cases():
    # level, nose east (ENU heading 0) is NED yaw +90 deg, no roll or pitch
    r, p, y = fn.euler_zyx(fn.rot_enu_flu_to_ned_frd(np.eye(3)))
    assert np.allclose((r, p, y), (0.0, 0.0, math.pi / 2))
    # nose north in ENU (heading +90 deg) is NED yaw 0
    Rz = np.array(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    assert np.allclose(fn.euler_zyx(fn.rot_enu_flu_to_ned_frd(Rz)), (0.0, 0.0, 0.0), atol=1e-12)
    # a right roll (NED roll +0.3) raises the FLU left (y) axis: its world z component > 0
    R = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(0.3, 0.0, 0.0))
    assert math.isclose(R[2, 1], math.sin(0.3), abs_tol=1e-12)
    # nose up (NED pitch +0.2) raises the forward axis
    R = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(0.0, 0.2, 0.0))
    assert math.isclose(R[2, 0], math.sin(0.2), abs_tol=1e-12)
    # climbing 1 m/s is vz = -1 in NED; 2 m north is x = 2
    assert np.array_equal(fn.enu_to_ned((0.0, 2.0, 1.0)), (2.0, 0.0, -1.0))
    # a positive FRD yaw rate (clockwise seen from above) is a negative FLU yaw rate
    assert np.array_equal(fn.frd_to_flu((0.0, 0.0, 0.5)), (0.0, -0.0, -0.5))
