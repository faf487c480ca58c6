"""The image rows where a far person can stand: the band the full-size detection pass needs.

A person far from the camera is small and stands near the horizon; one near it is large and
found by the fast pass at a small image size (``perception.backends.AlternatingDetector``). So
the full-size pass looks only at the rows that people between ``near`` and ``far`` metres
(feet on the floor, ``z = 0`` in the world frame, heads up to ``height``) can cover: on the
sample recording (head camera 15° down) 256 of 480 rows, about half the time of a full pass.

The band is found by standing people on two rings around the camera (every degree, at ``near``
and ``far``), projecting their feet and heads, and taking the rows of those in view. Along one
bearing a point's row moves monotonically with its distance, so the rings bound every person
between them. The band is widened by ``margin`` pixels and rounded outwards to multiples of
``step`` rows, so a camera with a fixed tilt gives one band height.
"""

from __future__ import annotations

import math

import numpy as np

from calib.camera import CameraModel
from calib.transform import Transform

__all__ = ["far_rows"]

#: Unit vectors of every whole degree of bearing: where the rings' people stand.
_RING = np.stack([np.cos(np.radians(np.arange(360.0))), np.sin(np.radians(np.arange(360.0)))], 1)


def far_rows(
    camera: CameraModel,
    world_from_optical: Transform,
    near: float,
    far: float,
    *,
    height: float = 2.0,
    margin: int = 16,
    step: int = 32,
) -> tuple[int, int]:
    """Rows ``[top, bottom)`` of ``camera``'s image that people between ``near`` and ``far``
    metres from the camera (on the floor, up to ``height`` tall) can cover; ``(0, 0)`` when
    none of them is in view.

    Args:
        camera: the intrinsics (the lens model included).
        world_from_optical: the camera's optical frame in the world frame (floor at z = 0).
        near, far: the distances along the floor [m], 0 < near ≤ far.
        height: the tallest person [m].
        margin: pixels added above and below (a box is a little larger than its person).
        step: both ends rounded outwards to multiples of this many rows.

    Raises:
        ValueError: ``near``/``far`` out of order or not positive, or ``step`` < 1.
    """
    if not (0 < near <= far) or not math.isfinite(far):
        msg = f"far_rows: need 0 < near <= far < inf, got near={near}, far={far}"
        raise ValueError(msg)
    if step < 1 or margin < 0:
        msg = f"far_rows: step must be >= 1 and margin >= 0, got {step}, {margin}"
        raise ValueError(msg)
    cx, cy = world_from_optical.translation[:2]
    spots = np.concatenate([(cx, cy) + d * _RING for d in (near, far)])
    optical = world_from_optical.inverse().apply(
        np.concatenate([np.column_stack([spots, np.full(len(spots), z)]) for z in (0.0, height)])
    )
    feet, head = optical[: len(spots)], optical[len(spots) :]
    # in front and near the view by the pinhole model first: a lens model's polynomial folds
    # points far outside the view back into the image
    front = feet[:, 2] > 0.05
    u = camera.K[0, 0] * feet[:, 0] / np.where(front, feet[:, 2], 1.0) + camera.K[0, 2]
    near_view = front & (u >= -0.25 * camera.width) & (u <= 1.25 * camera.width)
    feet, head = feet[near_view], head[near_view]
    # a head behind the camera's plane (a camera looking steeply down): the body up to it
    behind = head[:, 2] <= 0.05
    t = (feet[:, 2] - 0.05) / np.where(behind, feet[:, 2] - head[:, 2], 1.0)
    head = np.where(behind[:, None], feet + t[:, None] * (head - feet), head)
    uv, head_v = camera.project(feet), camera.project(head)[:, 1]
    lo, hi = np.minimum(uv[:, 1], head_v), np.maximum(uv[:, 1], head_v)
    seen = (uv[:, 0] >= 0) & (uv[:, 0] <= camera.width) & (hi >= 0) & (lo <= camera.height)
    if not seen.any():
        return 0, 0
    lo, hi = lo[seen], hi[seen]
    top = max(0, math.floor((float(lo.min()) - margin) / step) * step)
    bottom = min(camera.height, math.ceil((float(hi.max()) + margin) / step) * step)
    return (top, bottom) if bottom > top else (0, 0)
