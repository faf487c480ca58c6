"""Estimate the camera's height, pitch and roll from the floor seen in a depth image (RANSAC).

People, furniture and walls are outliers: the floor is the plane with the most depth points whose
normal points roughly up (the camera above it, looking forward or down). Yaw and the position on
the floor cannot be seen from the floor and are left to the caller (0 by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.calibfile import camera_pose
from calib.camera import CameraModel
from calib.errors import CalibError
from calib.transform import Transform

__all__ = ["FloorConfig", "FloorEstimate", "estimate_floor"]


@dataclass(frozen=True)
class FloorConfig:
    """RANSAC parameters.

    Attributes:
        max_points: depth points sampled from the image (fewer is faster, noisier).
        iterations: RANSAC hypotheses.
        inlier_distance: a point within this distance of the plane supports it [m]; raise it for
            noisy far depth, lower it to reject low clutter.
        max_tilt_deg: largest angle between the floor normal and the camera's "up" (−y of the
            optical frame); planes tilted more (walls, people) are rejected.
        max_roll_deg: largest camera roll accepted; robot heads do not roll much, and a
            steeply rolled "floor" is a wall or a person.
        min_inliers: fewest supporting points for an estimate.
        min_inlier_fraction: least share of the sampled points on the floor; below it the floor
            is not really in view (shiny floors give no depth) and no estimate is made.
        max_range: ignore depth beyond this [m] (noise grows with range²).
    """

    max_points: int = 6000
    iterations: int = 300
    inlier_distance: float = 0.02
    max_tilt_deg: float = 70.0
    max_roll_deg: float = 20.0
    min_inliers: int = 300
    min_inlier_fraction: float = 0.15
    max_range: float = 6.0


@dataclass(frozen=True)
class FloorEstimate:
    """The floor plane in the optical frame: ``normal · p + height = 0`` for floor points p.

    Attributes:
        normal: (3,) unit normal pointing up (towards the camera) in the optical frame.
        height: camera centre above the floor [m].
        pitch: camera pitch, positive looking down [rad].
        roll: camera roll [rad].
        inliers: points supporting the plane.
        points: points used.
    """

    normal: np.ndarray
    height: float
    pitch: float
    roll: float
    inliers: int
    points: int

    def pose(self, xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> Transform:
        """Optical frame → robot frame (floor at z = 0), camera above ``xy`` facing ``yaw``."""
        return camera_pose(np.array([xy[0], xy[1], self.height]), self.roll, self.pitch, yaw)


def _plane(p: np.ndarray) -> tuple[np.ndarray, float] | None:
    n = np.cross(p[1] - p[0], p[2] - p[0])
    norm = np.linalg.norm(n)
    if norm < 1e-9:
        return None
    n /= norm
    return n, -float(n @ p[0])


def estimate_floor(
    depth: np.ndarray,
    camera: CameraModel,
    rng: np.random.Generator,
    cfg: FloorConfig = FloorConfig(),
) -> FloorEstimate:
    """Fit the floor in a depth image (H, W) [m], NaN or 0 where invalid.

    Raises:
        CalibError: too few valid depth points or no floor-like plane.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != (camera.height, camera.width):
        msg = f"depth: expected shape ({camera.height}, {camera.width}), got {depth.shape}"
        raise CalibError(msg)
    valid = np.isfinite(depth) & (depth > 0) & (depth < cfg.max_range)
    rows, cols = np.nonzero(valid)
    if len(rows) < cfg.min_inliers:
        msg = f"only {len(rows)} valid depth pixels (need {cfg.min_inliers}) to find the floor"
        raise CalibError(msg)
    pick = rng.choice(len(rows), size=min(cfg.max_points, len(rows)), replace=False)
    px = np.stack([cols[pick], rows[pick]], axis=1).astype(np.float64)
    pts = camera.backproject(px, depth[rows[pick], cols[pick]])
    up_prior = np.array([0.0, -1.0, 0.0])
    cos_max = np.cos(np.deg2rad(cfg.max_tilt_deg))
    max_roll = np.deg2rad(cfg.max_roll_deg)
    best: tuple[int, np.ndarray, float] | None = None
    for _ in range(cfg.iterations):
        hyp = _plane(pts[rng.choice(len(pts), 3, replace=False)])
        if hyp is None:
            continue
        n, d = hyp
        if d < 0:  # orient the normal towards the camera (origin on the positive side)
            n, d = -n, -d
        if n @ up_prior < cos_max or abs(np.arctan2(-n[0], -n[1])) > max_roll:
            continue
        count = int(np.sum(np.abs(pts @ n + d) < cfg.inlier_distance))
        if best is None or count > best[0]:
            best = (count, n, d)
    need = max(cfg.min_inliers, int(cfg.min_inlier_fraction * len(pts)))
    if best is None or best[0] < need:
        found = 0 if best is None else best[0]
        msg = (
            f"no floor plane found: the best has {found} of {len(pts)} depth points, "
            f"need {need}; is the floor in view with valid depth?"
        )
        raise CalibError(msg)
    _, n, d = best
    inl = pts[np.abs(pts @ n + d) < cfg.inlier_distance]
    # least-squares refinement on the inliers
    c = inl.mean(axis=0)
    n = np.linalg.svd(inl - c)[2][2]
    d = -float(n @ c)
    if d < 0:
        n, d = -n, -d
    inliers = int(np.sum(np.abs(pts @ n + d) < cfg.inlier_distance))
    pitch = float(np.arcsin(np.clip(-n[2], -1.0, 1.0)))
    roll = float(np.arctan2(-n[0], -n[1]))
    return FloorEstimate(n, d, pitch, roll, inliers, len(pts))
