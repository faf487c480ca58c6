"""Checking observations against hand-labelled torso rectangles (real recordings without
ground-truth positions).

A labelled person's reference range is the median of the valid depth pixels inside their torso
rectangle, back-projected at the rectangle's centre: the distance along the floor from the
camera to the front of their body. An observation is theirs when the torso region of its
detection box holds the rectangle's centre; its range is the distance along the floor from the
camera to the observation, less the body radius that localisation adds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calib.camera import CameraModel
from calib.records import PersonObservation
from calib.transform import Transform
from perception.localize import LocalizeConfig

__all__ = ["LabelCheck", "check_label", "torso_range"]


def torso_range(
    depth: np.ndarray,
    camera: CameraModel,
    world_from_optical: Transform,
    rect: Sequence[float],
    *,
    min_valid_fraction: float = 0.3,
    cfg: LocalizeConfig = LocalizeConfig(),
) -> float | None:
    """Range along the floor [m] of the torso in ``rect`` (x1, y1, x2, y2) [px]; None when
    under ``min_valid_fraction`` of its pixels have depth or the depth is outside the sensor's
    usable range (``cfg.min_depth`` .. ``cfg.max_depth``)."""
    x1, y1, x2, y2 = (int(v) for v in rect)
    patch = np.asarray(depth[y1:y2, x1:x2], dtype=np.float64)
    valid = np.isfinite(patch) & (patch > 0)
    if patch.size == 0 or valid.mean() < min_valid_fraction:
        return None
    z = float(np.median(patch[valid]))
    if not cfg.min_depth <= z <= cfg.max_depth:
        return None
    centre = np.array([[(x1 + x2) / 2, (y1 + y2) / 2]])
    p = world_from_optical.apply(camera.backproject(centre, np.array([z])))
    return float(np.linalg.norm(p[0, :2] - world_from_optical.translation[:2]))


@dataclass(frozen=True)
class LabelCheck:
    """How one labelled person fared in one frame.

    Attributes:
        reference: their torso's range [m], or None where their depth is not valid.
        detected: a detection box holds their torso rectangle's centre.
        observed: range of their observation [m], or None when none was made.
    """

    reference: float | None
    detected: bool
    observed: float | None

    @property
    def error(self) -> float | None:
        """Observed − reference range [m], where both exist."""
        if self.reference is None or self.observed is None:
            return None
        return self.observed - self.reference


def _holds(box: np.ndarray, rect: Sequence[float], cfg: LocalizeConfig) -> bool:
    """The box's torso region (where localisation looks) holds the rectangle's centre."""
    u, v = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
    x1, y1, x2, y2 = box
    cols = x1 + np.array(cfg.region_x) * (x2 - x1)
    rows = y1 + np.array(cfg.region_y) * (y2 - y1)
    return bool(cols[0] <= u <= cols[1] and rows[0] <= v <= rows[1])


def check_label(
    rect: Sequence[float],
    boxes: np.ndarray,
    observations: Sequence[PersonObservation],
    depth: np.ndarray,
    camera: CameraModel,
    world_from_optical: Transform,
    cfg: LocalizeConfig = LocalizeConfig(),
) -> LabelCheck:
    """Reference range, detection and observation of the person labelled by ``rect``: their
    box is the smallest detection box whose torso region holds the rectangle's centre, their
    observation the one made from that box."""
    reference = torso_range(depth, camera, world_from_optical, rect, cfg=cfg)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    holding = [b for b in boxes if _holds(b, rect, cfg)]
    if not holding:
        return LabelCheck(reference, False, None)
    box = min(holding, key=lambda b: (b[2] - b[0]) * (b[3] - b[1]))
    mine = [o for o in observations if np.allclose(o.box_xyxy, box, atol=1e-3)]
    observed = None
    if mine:
        centre = world_from_optical.translation[:2]
        observed = float(np.linalg.norm(mine[0].xy - centre)) - cfg.body_radius
    return LabelCheck(reference, True, observed)
