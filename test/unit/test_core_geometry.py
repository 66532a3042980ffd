"""Identities (1.3.4)-(1.3.7) of S and Pi, and the SO(3) helpers, on random inputs."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tps_control import geometry as geo
from tps_control import rot3, vec3

finite = st.floats(-10, 10, allow_nan=False)
vectors = st.tuples(finite, finite, finite).map(np.array)
nonzero = vectors.filter(lambda x: np.linalg.norm(x) > 1e-3)
units = nonzero.map(lambda x: x / np.linalg.norm(x))
rotations = st.integers(0, 2**32 - 1).map(lambda s: Rotation.random(random_state=s).as_matrix())


@given(vectors, vectors)
def test_S_is_the_cross_product_and_S_inv_inverts_it(x, y):
    assert np.allclose(geo.S(x) @ y, np.cross(x, y), atol=1e-12)
    assert np.allclose(geo.S_inv(geo.S(x)), x)
    assert np.allclose(geo.cross(x, y), np.cross(x, y), atol=1e-12)
    assert np.allclose(vec3.cross(tuple(x), tuple(y)), np.cross(x, y), atol=1e-12)


@given(rotations, vectors)
def test_P1_rotation_commutes_with_S(R, x):
    """(1.3.4): R S(x) = S(R x) R."""
    assert np.allclose(R @ geo.S(x), geo.S(R @ x) @ R, atol=1e-10)


@given(units)
def test_P2_projection_is_minus_S_squared(n):
    """(1.3.5): Pi(n) = S(n)^T S(n) = -S(n) S(n)."""
    Sn = geo.S(n)
    assert np.allclose(geo.Pi(n), Sn.T @ Sn, atol=1e-12)
    assert np.allclose(geo.Pi(n), -Sn @ Sn, atol=1e-12)


@given(units, units)
def test_P3_norms_of_S_and_Pi(n, m):
    """(1.3.6): |S(n) m|^2 = |Pi(n) m|^2 = 1 - (n^T m)^2."""
    expected = 1.0 - (n @ m) ** 2
    assert math.isclose(np.sum((geo.S(n) @ m) ** 2), expected, abs_tol=1e-12)
    assert math.isclose(np.sum((geo.Pi(n) @ m) ** 2), expected, abs_tol=1e-12)


@given(rotations, st.lists(finite, min_size=9, max_size=9).map(lambda a: np.reshape(a, (3, 3))))
def test_P4_vee_of_antisymmetric_part(R, A):
    """(1.3.7): R S^-1(A - A^T) = S^-1(R A R^T - R A^T R^T)."""
    lhs = R @ geo.S_inv(A - A.T)
    rhs = geo.S_inv(R @ A @ R.T - R @ A.T @ R.T)
    assert np.allclose(lhs, rhs, atol=1e-9)


@given(vectors)
def test_exp_matches_scipy_and_is_a_rotation(phi):
    R = geo.exp_so3(phi)
    assert geo.is_rotation(R, tol=1e-12)
    assert np.allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)


@settings(max_examples=50)
@given(vectors.filter(lambda x: np.linalg.norm(x) < 3.0), vectors)
def test_dexp_inv_against_finite_differences(phi, w):
    """d/dt exp(S(phi)) = exp(S(phi)) S(w) when phi' = dexp_inv(phi) w."""
    h = 1e-6
    dphi = geo.dexp_inv_so3(phi, w)
    fd = (geo.exp_so3(phi + h * dphi) - geo.exp_so3(phi - h * dphi)) / (2 * h)
    assert np.allclose(fd, geo.exp_so3(phi) @ geo.S(w), atol=1e-7 * (1 + np.linalg.norm(w)))


@given(rotations)
def test_quaternion_round_trip_and_ros_order(R):
    q = geo.rot_to_quat(R)
    assert q[3] >= 0 and math.isclose(np.linalg.norm(q), 1.0, abs_tol=1e-12)
    assert np.allclose(geo.quat_to_rot(q), R, atol=1e-12)
    # scipy's as_quat is (x, y, z, w), the ROS order: same rotation up to sign
    qs = Rotation.from_matrix(R).as_quat()
    assert np.allclose(q, qs * np.sign(qs[3] if qs[3] != 0 else 1.0), atol=1e-9)


def test_is_rotation_rejects_bad_matrices():
    R = geo.rot_z(0.3)
    assert geo.is_rotation(R)
    assert not geo.is_rotation(np.diag((1.0, 1.0, -1.0)))  # reflection, det -1
    assert not geo.is_rotation(1.01 * R)
    bad = R.copy()
    bad[0, 0] = np.nan
    assert not geo.is_rotation(bad)
    assert not geo.is_rotation(np.eye(2))


def test_non_unit_quaternion_is_an_error():
    try:
        geo.quat_to_rot((0.0, 0.0, 0.0, 2.0))
    except ValueError as err:
        assert "unit quaternion" in str(err)
    else:
        raise AssertionError("non-unit quaternion accepted")


# -- tps_control.rot3 (float tuples) against the numpy functions above ------------------------
_phi = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


@settings(max_examples=200, deadline=None)
@given(_phi, _phi, st.lists(st.floats(-10, 10), min_size=3, max_size=3))
def test_rot3_matches_geometry(a, b, v):
    A, B = geo.exp_so3(np.array(a)), geo.exp_so3(np.array(b))
    np.testing.assert_allclose(rot3.exp(a), A, atol=1e-14)
    np.testing.assert_allclose(rot3.mul(rot3.exp(a), rot3.exp(b)), A @ B, atol=1e-13)
    np.testing.assert_allclose(rot3.mul_t(rot3.exp(a), rot3.exp(b)), A.T @ B, atol=1e-13)
    np.testing.assert_allclose(rot3.apply(rot3.exp(a), v), A @ np.array(v), atol=1e-12)
    np.testing.assert_allclose(rot3.apply_t(rot3.exp(a), v), A.T @ np.array(v), atol=1e-12)
    np.testing.assert_allclose(rot3.rot_to_quat(rot3.from_array(A)), geo.rot_to_quat(A), atol=1e-14)
    np.testing.assert_allclose(rot3.quat_to_rot(*geo.rot_to_quat(A)), A, atol=1e-14)
    np.testing.assert_allclose(rot3.exp(rot3.log(rot3.from_array(A))), A, atol=1e-12)
    assert np.linalg.norm(rot3.log(rot3.from_array(A))) <= math.pi + 1e-12
