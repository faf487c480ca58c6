import numpy as np
import pytest

from calib.errors import CalibError
from calib.transform import Transform, matrix_to_quat, quat_to_matrix, rpy_to_matrix, slerp

S = np.sqrt(0.5)


def test_quaternion_of_quarter_turn_about_z():
    R = quat_to_matrix([0.0, 0.0, S, S])
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(matrix_to_quat(R), [0, 0, S, S], atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_quaternion_round_trip(seed):
    q = np.random.default_rng(seed).normal(size=4)
    q /= np.linalg.norm(q)
    q = q if q[3] >= 0 else -q
    np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)


def test_half_turn_quaternions():
    for axis in np.eye(3):
        q = np.r_[axis, 0.0]
        np.testing.assert_allclose(np.abs(matrix_to_quat(quat_to_matrix(q))), np.abs(q), atol=1e-12)


def test_rpy_pitch_down_tilts_x_towards_minus_z():
    R = rpy_to_matrix(0.0, np.deg2rad(15), 0.0)
    x = R @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(x, [np.cos(np.deg2rad(15)), 0, -np.sin(np.deg2rad(15))], atol=1e-12)


def test_slerp_midpoint_is_half_the_angle():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 90° about z
    q = slerp(q0, q1, 0.5)
    np.testing.assert_allclose(q, [0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)], atol=1e-12)
    # the shorter arc: -q1 is the same rotation
    np.testing.assert_allclose(np.abs(slerp(q0, -q1, 0.5)), np.abs(q), atol=1e-12)


def test_compose_inverse_apply():
    a = Transform(quat_to_matrix([0, 0, S, S]), np.array([1.0, 0.0, 0.0]))
    b = Transform(np.eye(3), np.array([0.0, 2.0, 0.5]))
    p = np.array([[1.0, 0.0, 0.0]])
    # b then a: (1, 2, 0.5) → rotate 90° → (-2, 1, 0.5) → shift → (-1, 1, 0.5)
    np.testing.assert_allclose((a @ b).apply(p), [[-1.0, 1.0, 0.5]], atol=1e-12)
    np.testing.assert_allclose((a @ a.inverse()).matrix(), np.eye(4), atol=1e-12)


def test_interpolate_translation_and_rotation():
    a = Transform.identity()
    b = Transform(quat_to_matrix([0, 0, S, S]), np.array([2.0, 0.0, 0.0]))
    m = Transform.interpolate(a, b, 0.5)
    np.testing.assert_allclose(m.translation, [1, 0, 0])
    np.testing.assert_allclose(m.quat, [0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)], atol=1e-12)


def test_validation_messages():
    with pytest.raises(CalibError, match=r"rotation: expected shape \(3, 3\), got \(2, 2\)"):
        Transform(np.eye(2), np.zeros(3))
    with pytest.raises(CalibError, match="not a proper rotation"):
        Transform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(CalibError, match="not a proper rotation"):
        Transform(np.diag([-1.0, -1.0, -1.0]), np.zeros(3))  # orthogonal, det −1


def test_rotation_tolerance_is_allclose_atol_1e6():
    # np.allclose(R·Rᵀ, I, atol=1e-6): |R·Rᵀ − I| ≤ 1e-6 + 1e-5·|I| (rtol on the diagonal)
    def rot(diag: float, off: float) -> np.ndarray:
        return np.array([[diag, off, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

    # (1 + 5e-6)² − 1 ≈ 1.0e-5 ≤ 1.1e-5 on the diagonal: kept
    Transform(rot(1 + 5e-6, 0.0), np.zeros(3))
    # (1 + 6e-6)² − 1 ≈ 1.2e-5 > 1.1e-5: refused
    with pytest.raises(CalibError, match="not a proper rotation"):
        Transform(rot(1 + 6e-6, 0.0), np.zeros(3))
    # off the diagonal only atol: R·Rᵀ has 2e-6 at (0, 1) and (1, 0) > 1e-6, refused
    with pytest.raises(CalibError, match="not a proper rotation"):
        Transform(np.array([[1.0, 2e-6, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))
    # 0.9e-6 there: kept (and its diagonal grew by 8.1e-13)
    Transform(np.array([[1.0, 0.9e-6, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


def test_quaternion_errors():
    with pytest.raises(CalibError, match="zero or non-finite norm"):
        quat_to_matrix([0, 0, 0, 0])
    with pytest.raises(CalibError, match=r"translation: expected 3 finite values, got \[1.0, nan"):
        Transform.from_quat([1, np.nan, 0], [0, 0, 0, 1])
    with pytest.raises(CalibError, match="zero or non-finite norm"):
        Transform.from_quat([0, 0, 0], [0, 0, 0, 0])


def test_from_quat_normalises_into_a_proper_rotation():
    # (0, 0, 2, 2) is a quarter turn about z, not normalised
    t = Transform.from_quat([1, 2, 3], [0, 0, 2, 2])
    assert np.allclose(t.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert np.allclose(t.rotation @ t.rotation.T, np.eye(3)) and np.linalg.det(t.rotation) > 0
    assert t.translation.dtype == np.float64 and t.translation.tolist() == [1.0, 2.0, 3.0]
