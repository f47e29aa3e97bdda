import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anima.motion import rotations as R


def test_euler_to_quat_matches_scipy_intrinsic():
    rng = np.random.default_rng(0)
    angles = rng.uniform(-1.2, 1.2, (50, 3))
    q = R.euler_to_quat(angles, "zyx")
    ref = Rotation.from_euler("ZYX", angles).as_quat()[:, [3, 0, 1, 2]]
    assert np.allclose(R.quat_positive(q), R.quat_positive(ref), atol=1e-12)


def test_quat_to_euler_inverts_euler_to_quat():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.4, 1.4, (50, 3))
    assert np.allclose(R.quat_to_euler(R.euler_to_quat(angles, "xyz"), "xyz"), angles, atol=1e-10)


def test_quat_rotate_and_mul_agree_with_matrices():
    rng = np.random.default_rng(2)
    a, b = R.quat_normalize(rng.normal(size=(2, 10, 4)))
    v = rng.normal(size=(10, 3))
    ma, mb = R.quat_to_matrix(a), R.quat_to_matrix(b)
    assert np.allclose(R.quat_rotate(R.quat_mul(a, b), v), np.einsum("nij,njk,nk->ni", ma, mb, v))


def test_slerp_endpoints_and_midpoint_angle():
    q0 = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.0)
    q1 = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 1.0)
    assert np.allclose(R.slerp(q0, q1, 0.0), q0)
    assert np.allclose(R.slerp(q0, q1, 1.0), q1)
    assert R.quat_angle(R.slerp(q0, q1, 0.5)) == pytest.approx(0.5)


def test_project_to_single_axis_recovers_hinge_angle():
    q = R.euler_to_quat(np.array([[0.7]]), "x")
    assert R.project_to_axes(q, "x")[0, 0] == pytest.approx(0.7)


def test_heading_of_pure_yaw():
    q = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 2.0)
    assert R.heading_angle(q) == pytest.approx(2.0)


def test_angular_velocity_of_constant_spin():
    t = np.arange(10) / 30.0
    q = R.quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), 3.0 * t)
    w = R.angular_velocity(q, 1 / 30.0)
    assert np.allclose(w, [0.0, 3.0, 0.0])
