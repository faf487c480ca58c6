"""Rigid transforms and unit quaternions (ROS order: x, y, z, w)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from calib.errors import CalibError

__all__ = [
    "Transform",
    "matrix_to_quat",
    "quat_to_matrix",
    "rpy_to_matrix",
    "slerp",
]


def quat_to_matrix(q: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (x, y, z, w); normalised first.

    Raises:
        CalibError: a zero or non-finite quaternion.
    """
    q = np.asarray(q, dtype=np.float64).reshape(4)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 1e-12:
        msg = f"quaternion {q.tolist()} has no rotation (zero or non-finite norm)"
        raise CalibError(msg)
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) with w ≥ 0 of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
        )
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = np.empty(4)
        q[i] = s / 4
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation R = Rz(yaw) · Ry(pitch) · Rx(roll) (URDF / tf convention) [rad]."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions, along the shorter arc."""
    q0 = np.asarray(q0, dtype=np.float64) / np.linalg.norm(q0)
    q1 = np.asarray(q1, dtype=np.float64) / np.linalg.norm(q1)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: linear interpolation is exact enough and stable
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - t) * theta) * q0 + np.sin(t * theta) * q1) / np.sin(theta)


_EYE = np.eye(3)
_TOLERANCE = 1e-6 + 1e-5 * _EYE  # np.allclose's atol + rtol·|I|


@dataclass(frozen=True)
class Transform:
    """A rigid transform: ``p_parent = rotation @ p_child + translation``.

    Attributes:
        rotation: (3, 3) proper rotation matrix.
        translation: (3,) [m].
    """

    rotation: np.ndarray
    translation: np.ndarray

    def __post_init__(self) -> None:
        R = np.asarray(self.rotation, dtype=np.float64)
        t = np.asarray(self.translation, dtype=np.float64)
        if R.shape != (3, 3):
            msg = f"rotation: expected shape (3, 3), got {R.shape}"
            raise CalibError(msg)
        if t.shape != (3,):
            msg = f"translation: expected shape (3,), got {t.shape}"
            raise CalibError(msg)
        if not (np.isfinite(R).all() and np.isfinite(t).all()):
            msg = "transform has non-finite values"
            raise CalibError(msg)
        # np.allclose(R @ R.T, I, atol=1e-6) without its overhead (a fifth of the time; it was
        # most of building a transform): |R·Rᵀ − I| ≤ 1e-6 + 1e-5·|I|
        if (np.abs(R @ R.T - _EYE) > _TOLERANCE).any() or np.linalg.det(R) < 0:
            msg = "rotation is not a proper rotation matrix (R·Rᵀ ≠ I or det < 0)"
            raise CalibError(msg)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "translation", t)

    @classmethod
    def identity(cls) -> Transform:
        return cls._trusted(np.eye(3), np.zeros(3))

    @classmethod
    def from_quat(cls, translation: npt.ArrayLike, quat_xyzw: npt.ArrayLike) -> Transform:
        """From a translation [m] and a quaternion (x, y, z, w).

        Raises:
            CalibError: a translation not of 3 finite values, or a zero or non-finite quaternion.
        """
        t = np.asarray(translation, dtype=np.float64)
        if t.shape != (3,) or not np.isfinite(t).all():
            msg = f"translation: expected 3 finite values, got {t.tolist()}"
            raise CalibError(msg)
        # a normalised quaternion's matrix is a rotation: the constructor's checks, which cost
        # most of reading a TF message, are not needed
        return cls._trusted(quat_to_matrix(quat_xyzw), t)

    @property
    def quat(self) -> np.ndarray:
        """Rotation as a quaternion (x, y, z, w), w ≥ 0."""
        return matrix_to_quat(self.rotation)

    @classmethod
    def _trusted(cls, rotation: np.ndarray, translation: np.ndarray) -> Transform:
        """A transform built from one known to be valid (composition, inverse, interpolation):
        without the checks of the constructor, which cost most of a TF lookup."""
        t = object.__new__(cls)
        object.__setattr__(t, "rotation", rotation)
        object.__setattr__(t, "translation", translation)
        return t

    def __matmul__(self, other: Transform) -> Transform:
        """Composition: ``(a @ b).apply(p) == a.apply(b.apply(p))``."""
        return Transform._trusted(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def inverse(self) -> Transform:
        Rt = self.rotation.T
        return Transform._trusted(Rt, -Rt @ self.translation)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform points (n, 3) or a single point (3,) [m]."""
        p = np.asarray(points, dtype=np.float64)
        return p @ self.rotation.T + self.translation

    def matrix(self) -> np.ndarray:
        """Homogeneous (4, 4) matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    @staticmethod
    def interpolate(a: Transform, b: Transform, t: float) -> Transform:
        """Linear in translation, slerp in rotation; t = 0 gives a, t = 1 gives b."""
        q = slerp(a.quat, b.quat, t)
        return Transform._trusted(quat_to_matrix(q), (1 - t) * a.translation + t * b.translation)
