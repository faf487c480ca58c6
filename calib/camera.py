"""Pinhole camera model with OpenCV distortion (plumb_bob, rational_polynomial)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calib.errors import CalibError

__all__ = ["DISTORTION_MODELS", "CameraModel", "depth_sigma"]

#: ROS distortion model names → number of coefficients OpenCV reads.
DISTORTION_MODELS = {"plumb_bob": 5, "rational_polynomial": 8, "none": 0}


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera; points are in its optical frame (x right, y down, z forward).

    Attributes:
        width, height: image size [px].
        K: (3, 3) intrinsic matrix [px].
        D: (n,) distortion coefficients (k1, k2, p1, p2, k3[, k4, k5, k6]); empty for none.
        distortion_model: ``plumb_bob``, ``rational_polynomial`` or ``none``.
        frame_id: the optical frame.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    distortion_model: str = "plumb_bob"
    frame_id: str = ""

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            msg = f"K: expected shape (3, 3), got {K.shape}"
            raise CalibError(msg)
        if not (K[0, 0] > 0 and K[1, 1] > 0) or not np.all(np.isfinite(K)):
            msg = f"K: focal lengths must be positive and finite, got fx={K[0, 0]}, fy={K[1, 1]}"
            raise CalibError(msg)
        if self.width <= 0 or self.height <= 0:
            msg = f"image size must be positive, got {self.width}×{self.height}"
            raise CalibError(msg)
        model = self.distortion_model or "none"
        if model not in DISTORTION_MODELS:
            msg = f"unknown distortion model {model!r}; supported: {', '.join(DISTORTION_MODELS)}"
            raise CalibError(msg)
        D = np.asarray(self.D, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(D)):
            msg = "D: distortion coefficients must be finite"
            raise CalibError(msg)
        need = DISTORTION_MODELS[model]
        if len(D) > need and np.any(D[need:] != 0):
            msg = f"D: {model} takes {need} coefficients, got {len(D)}"
            raise CalibError(msg)
        D = np.concatenate([D, np.zeros(max(0, need - len(D)))])[:need]
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "distortion_model", model)

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.D != 0))

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) of points (n, 3) in the optical frame [m]; NaN for points behind it."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(p), 2), np.nan)
        front = p[:, 2] > 1e-9
        if not front.any():
            return out
        if self.distorted:
            px, _ = cv2.projectPoints(p[front], np.zeros(3), np.zeros(3), self.K, self.D)
            out[front] = px.reshape(-1, 2)
        else:
            uv = p[front, :2] / p[front, 2:3]
            out[front] = uv @ self.K[:2, :2].T + self.K[:2, 2]
        return out

    def undistort_points(self, pixels: np.ndarray) -> np.ndarray:
        """Normalised image coordinates (n, 2) (x/z, y/z) of pixels (n, 2)."""
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if len(px) == 0:
            return px.copy()
        if self.distorted:
            criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
            src = px.reshape(-1, 1, 2)
            if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
                und = cv2.undistortPointsIter(src, self.K, self.D, None, None, criteria)
            else:  # OpenCV 5 takes the criteria directly
                und = cv2.undistortPoints(src, self.K, self.D, criteria=criteria)
            return und.reshape(-1, 2)
        return (px - self.K[:2, 2]) / np.diag(self.K)[:2]

    def backproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Points (n, 3) in the optical frame at pixels (n, 2) with depth z (n,) [m]."""
        xy = self.undistort_points(pixels)
        z = np.asarray(depth, dtype=np.float64).reshape(-1, 1)
        return np.hstack([xy * z, z])


def depth_sigma(z: np.ndarray | float) -> np.ndarray:
    """Axial noise of a structured-light depth sensor (Kinect, Xtion) at depth z [m]:
    1.2 mm + 1.9 mm·(z − 0.4 m)² (Nguyen, Izadi, Lovell 2012)."""
    return 0.0012 + 0.0019 * (np.asarray(z, dtype=np.float64) - 0.4) ** 2
