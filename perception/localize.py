"""From a person's box and the depth image to where they stand on the floor, with a covariance.

1. **Depth**: the valid depth pixels of a central (torso) region of the box, leaving out the
   boxes of people standing in front (their feet are lower in the image); the person is the
   nearest sizeable cluster of depths (what is behind them is farther), so the depth is the
   median of the pixels within a band around a low percentile — not the median of the box,
   which lands on the wall when the box is mostly background.
2. **Back-projection** of the region's centre pixel at that depth through the camera model
   (distortion included), then into the world frame with the camera pose **at the image's
   stamp** (the caller looks it up).
3. **Floor**: the point is dropped vertically onto the floor and pushed back by ``body_radius``
   along the viewing direction, since the depth sees the front of the body, not its centre.
4. **Covariance**: the pixel and depth uncertainties (depth noise grows with range²) propagated
   through steps 2–3 with a numerical Jacobian, plus the body's own extent.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from calib.camera import CameraModel, depth_sigma
from calib.records import PersonObservation
from calib.transform import Transform

__all__ = ["LocalizeConfig", "box_depth", "localize"]

TOO_FEW_DEPTH = "too few valid depth pixels in the box"
OUT_OF_RANGE = "depth outside the sensor's range"


@dataclass(frozen=True)
class LocalizeConfig:
    """Localisation parameters.

    Attributes:
        region_x: horizontal span of the central region, as fractions of the box width.
        region_y: vertical span (fractions of the box height from its top): the torso.
        min_valid: fewest valid depth pixels in the region.
        band: depths within [p − band[0], p + band[1]] of the ``percentile`` p form the person.
        percentile: which low percentile anchors the foreground cluster.
        cut_percentile: the same for a box cut by the image border, whose region (its whole
            width) may hold only a sliver of the person beside the background.
        min_depth, max_depth: the sensor's usable range [m].
        body_radius: from the front of the body to its centre [m].
        pixel_sigma: uncertainty of the region's centre [px], plus ``box_sigma`` × box width.
        box_sigma: see ``pixel_sigma``.
        body_sigma: the body's own extent in the floor position [m].
        occluder_margin: a box whose bottom is this much lower [px] stands in front (its
            pixels are left out of the depth of the boxes behind it).
        duplicate_iou: a lower box whose horizontal extent overlaps this much (IoU) and whose
            top is within 10 % of the height is the same person's, not an occluder.
    """

    region_x: tuple[float, float] = (0.3, 0.7)
    region_y: tuple[float, float] = (0.15, 0.55)
    min_valid: int = 20
    band: tuple[float, float] = (0.25, 0.35)
    percentile: float = 20.0
    cut_percentile: float = 5.0
    min_depth: float = 0.4
    max_depth: float = 8.0
    body_radius: float = 0.15
    pixel_sigma: float = 2.0
    box_sigma: float = 0.05
    body_sigma: float = 0.05
    occluder_margin: float = 8.0
    duplicate_iou: float = 0.8


def _region(box: np.ndarray, shape: tuple[int, int], cfg: LocalizeConfig) -> tuple[int, ...]:
    h, w = shape
    x1, y1, x2, y2 = (float(v) for v in box)
    bw, bh = x2 - x1, y2 - y1
    c0 = min(max(math.floor(x1 + cfg.region_x[0] * bw), 0), w)
    c1 = min(max(math.ceil(x1 + cfg.region_x[1] * bw), 0), w)
    r0 = min(max(math.floor(y1 + cfg.region_y[0] * bh), 0), h)
    r1 = min(max(math.ceil(y1 + cfg.region_y[1] * bh), 0), h)
    return r0, r1, c0, c1


def percentile(values: np.ndarray, q: float) -> float:
    """``np.percentile(values, q)`` of a 1-D array without NaN, to the bit (its linear method),
    at a tenth of its overhead: localisation takes two order statistics of every box."""
    n = len(values)
    at = (n - 1) * (q / 100)
    lo = math.floor(at)
    hi = min(lo + 1, n - 1)
    part = np.partition(values, (lo, hi))
    a, b = float(part[lo]), float(part[hi])
    t = at - lo
    diff = b - a
    return b - diff * (1 - t) if t >= 0.5 else a + diff * t


def median(values: np.ndarray) -> float:
    """``np.median(values)`` of a non-empty 1-D array without NaN, to the bit."""
    n = len(values)
    mid = n // 2
    if n % 2:
        return float(np.partition(values, mid)[mid])
    part = np.partition(values, (mid - 1, mid))
    return (float(part[mid - 1]) + float(part[mid])) / 2


def box_depth(
    depth: np.ndarray,
    box: np.ndarray,
    cfg: LocalizeConfig = LocalizeConfig(),
    occluders: np.ndarray | None = None,
) -> tuple[float, tuple[float, float]] | None:
    """The person's depth [m] and the pixel (u, v) it belongs to (the box's centre column, the
    torso region's centre row), or None with too few valid pixels.

    ``depth`` is (H, W) float [m] with NaN (or 0) where invalid; the box may reach past the
    image border (it is clipped; a box cut by the left or right border is searched across its
    whole width, and the person's column is taken from their pixels). Pixels inside
    ``occluders`` (boxes (k, 4) of people standing in front) are left out, so a person partly
    hidden by a nearer one gets their own depth.
    """
    w = depth.shape[1]
    cut = bool(box[0] <= 1 or box[2] >= w - 1)  # part of the person is outside the image
    r0, r1, c0, c1 = _region(box, depth.shape, replace(cfg, region_x=(0.0, 1.0)) if cut else cfg)
    patch = depth[r0:r1, c0:c1]
    valid = np.isfinite(patch) & (patch > 0)
    for ox1, oy1, ox2, oy2 in np.asarray(occluders if occluders is not None else []).reshape(-1, 4):
        rr = slice(max(int(np.floor(oy1)) - r0, 0), max(int(np.ceil(oy2)) - r0, 0))
        cc = slice(max(int(np.floor(ox1)) - c0, 0), max(int(np.ceil(ox2)) - c0, 0))
        valid[rr, cc] = False
    if np.count_nonzero(valid) < cfg.min_valid:
        return None
    d = patch[valid].astype(np.float64)
    p = percentile(d, cfg.cut_percentile if cut else cfg.percentile)
    fg = (d >= p - cfg.band[0]) & (d <= p + cfg.band[1])
    if np.count_nonzero(fg) < cfg.min_valid:
        return None
    x1, y1, x2, y2 = (float(b) for b in box)
    u = 0.5 * (x1 + x2)  # the box is centred on the person; the region is its torso
    if cut:  # the box is not centred on a person cut by the border: use where they are
        cols = np.nonzero(valid)[1][fg]
        u = median(cols.astype(np.float64)) + c0
    v = y1 + 0.5 * (cfg.region_y[0] + cfg.region_y[1]) * (y2 - y1)
    return median(d[fg]), (u, v)


def _occluders(boxes: np.ndarray, cfg: LocalizeConfig) -> np.ndarray:
    """(n, n) bool: ``[i, j]`` when box j's person stands in front of box i's: their feet are
    lower in the image (nearer on the floor). A box with the same sides and top is a second,
    longer box of the same person (NMS keeps both when their IoU is low), not someone in
    front."""
    box, front = boxes[:, None], boxes[None, :]
    lower = front[..., 3] > box[..., 3] + cfg.occluder_margin
    h = box[..., 3] - box[..., 1]
    overlap = np.minimum(front[..., 2], box[..., 2]) - np.maximum(front[..., 0], box[..., 0])
    span = np.maximum(front[..., 2], box[..., 2]) - np.minimum(front[..., 0], box[..., 0])
    same = (overlap >= cfg.duplicate_iou * span) & (np.abs(front[..., 1] - box[..., 1]) <= 0.1 * h)
    return lower & ~same


def _floor_xy(
    cam: CameraModel, world_from_optical: Transform, uvz: np.ndarray, body_radius: float
) -> np.ndarray:
    """(n, 3) pixels + depth → (n, 2) floor positions of the body centre in the world frame."""
    pts = cam.backproject(uvz[:, :2], uvz[:, 2])
    world = world_from_optical.apply(pts)
    centre = world_from_optical.translation
    horiz = world[:, :2] - centre[:2]
    norm = np.linalg.norm(horiz, axis=1, keepdims=True)
    return world[:, :2] + body_radius * horiz / np.maximum(norm, 1e-9)


def localize(
    stamp_ns: int,
    depth: np.ndarray,
    camera: CameraModel,
    world_from_optical: Transform,
    boxes: np.ndarray,
    scores: np.ndarray,
    cfg: LocalizeConfig = LocalizeConfig(),
) -> tuple[list[PersonObservation], Counter[str]]:
    """Observations for the boxes that have usable depth, and the reasons the others were not.

    Args:
        stamp_ns: the image's stamp.
        depth: (H, W) [m], NaN where invalid, registered to the colour image.
        camera: the colour camera.
        world_from_optical: camera pose at ``stamp_ns``.
        boxes: (n, 4) person boxes (x1, y1, x2, y2) [px]; scores (n,).
    """
    rejected: Counter[str] = Counter()
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    scores = np.asarray(scores).reshape(-1)
    kept: list[int] = []
    uvz: list[tuple[float, float, float]] = []
    in_front = _occluders(boxes, cfg)  # a box is never lower than itself: not its own
    for i, box in enumerate(boxes):
        found = box_depth(depth, box, cfg, boxes[in_front[i]])
        if found is None:
            rejected[TOO_FEW_DEPTH] += 1
            continue
        z, (u, v) = found
        if not cfg.min_depth <= z <= cfg.max_depth:
            rejected[OUT_OF_RANGE] += 1
            continue
        kept.append(i)
        uvz.append((u, v, z))
    if not kept:
        return [], rejected
    # every box's floor position and its numerical Jacobian w.r.t. (u, v, z), in one batch
    at = np.array(uvz)
    steps = np.array([1.0, 1.0, 0.01])
    probes = np.concatenate(
        [at[:, None], at[:, None] + np.diag(steps), at[:, None] - np.diag(steps)], 1
    )
    moved = _floor_xy(camera, world_from_optical, probes.reshape(-1, 3), cfg.body_radius)
    moved = moved.reshape(len(kept), 7, 2)
    J = ((moved[:, 1:4] - moved[:, 4:7]) / (2 * steps[:, None])).transpose(0, 2, 1)  # (n, 2, 3)
    widths = boxes[kept, 2] - boxes[kept, 0]
    s_px = cfg.pixel_sigma + cfg.box_sigma * widths
    S = np.zeros((len(kept), 3, 3))
    S[:, 0, 0] = S[:, 1, 1] = s_px**2
    S[:, 2, 2] = depth_sigma(at[:, 2]) ** 2
    covs = J @ S @ J.transpose(0, 2, 1) + np.eye(2) * cfg.body_sigma**2
    out = [
        PersonObservation(stamp_ns, moved[k, 0], covs[k], float(scores[i]), boxes[i])
        for k, i in enumerate(kept)
    ]
    return out, rejected
