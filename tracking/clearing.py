"""Does a laser scan see a spot on the floor free?

A spot is *seen free* when it lies inside the scan's field of view and range, and every ray
that passes within ``radius`` of it goes beyond it by ``margin`` (or returns nothing within the
scanner's range). A ray that stops before — on a person at the spot, or on something nearer that
casts a shadow over it — means the scan cannot tell, and the spot is not seen free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.records import Scan
from calib.transform import Transform

__all__ = ["ClearingConfig", "SpotView", "view_spots"]


@dataclass(frozen=True)
class ClearingConfig:
    """How the lidar clears a memory.

    Attributes:
        radius: half width of the corridor of rays that must see past the spot [m]: the size of
            a person, so that a memory a little off the person it stands for is not cleared by
            rays that pass beside them.
        margin: how far beyond the spot the rays must reach [m].
        min_rays: fewest rays that must cover the spot (far spots get few rays).
    """

    radius: float = 0.3
    margin: float = 0.3
    min_rays: int = 2


@dataclass(frozen=True)
class SpotView:
    """What a scan says about each spot: ``free`` (seen free), ``in_view`` (inside its field of
    view and range, whatever it saw there)."""

    free: np.ndarray
    in_view: np.ndarray


def view_spots(
    scan: Scan, world_from_laser: Transform, spots_xy: np.ndarray, cfg: ClearingConfig
) -> SpotView:
    """Which world-frame spots (n, 2) the scan sees free (see the module docstring)."""
    spots = np.asarray(spots_xy, dtype=np.float64).reshape(-1, 2)
    n = len(spots)
    free = np.zeros(n, dtype=bool)
    in_view = np.zeros(n, dtype=bool)
    if n == 0 or len(scan.ranges) == 0:
        return SpotView(free, in_view)
    laser_from_world = world_from_laser.inverse()
    z = world_from_laser.translation[2]
    local = laser_from_world.apply(np.column_stack([spots, np.full(n, z)]))[:, :2]
    dist = np.hypot(local[:, 0], local[:, 1])
    angle = np.arctan2(local[:, 1], local[:, 0])
    r = scan.ranges.astype(np.float64)
    # no return (inf, or beyond range_max): the ray went on; NaN or below range_min: unknown
    far = np.isposinf(r) | (np.isfinite(r) & (r > scan.range_max))
    known = far | (np.isfinite(r) & (r >= scan.range_min))
    reach = np.where(far, np.inf, r)
    inc = scan.angle_increment
    for i in range(n):
        d = dist[i]
        if d <= cfg.radius or d + cfg.margin > scan.range_max:
            continue
        half = math.asin(min(1.0, cfg.radius / d))
        k = (angle[i] - scan.angle_min) / inc  # fractional ray index of the spot
        k_half = half / abs(inc)
        lo, hi = math.ceil(k - k_half), math.floor(k + k_half)
        if lo < 0 or hi >= len(r) or hi - lo + 1 < cfg.min_rays:
            continue  # (partly) outside the field of view
        in_view[i] = True
        window = slice(lo, hi + 1)
        free[i] = bool(np.all(known[window]) and np.all(reach[window] > d + cfg.margin))
    return SpotView(free, in_view)
