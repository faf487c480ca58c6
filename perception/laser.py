"""People from the base laser: blobs of a person's width standing clear of what is behind them.

The head camera sees 63° ahead; the base laser (TIAGo's SICK-like scanner: ±110°) sees the
people beside the robot too, at leg height. A scan is cut into **segments** where neighbouring
returns jump by more than ``jump``; a segment is a person when

1. it spans ``min_width``–``max_width`` (two legs, or a body at scan height; a wall is longer),
   with at least ``min_points`` returns, its nearest within ``reach``;
2. it stands **in front** of what is beside it: the rays just outside it on both sides return
   farther by more than ``jump``, or nothing. A sliver of wall seen between two people has nearer
   returns beside it (the people), and is no one; nor is a segment at either end of the scan
   (a wall cut by the edge of the field of view looks short).

The person stands at the segment's centroid pushed back by ``depth`` along the ray (the laser
sees the front of the legs), with an isotropic uncertainty ``sigma``. ``fuse`` keeps a laser
observation only where the camera saw no one within ``fuse_radius``: the camera's positions are
the better ones where it sees.

Chair and table legs look like people to this test; the social map would then route round
them. It is off by default in replay and live (``Config.laser_people``, ``--laser-people``) until
it is checked on recordings with furniture; the closed-loop simulation (walls and people only)
uses it (README "Closed loop").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.records import PersonObservation, Scan
from calib.transform import Transform

__all__ = ["LaserPeopleConfig", "fuse", "laser_people"]


@dataclass(frozen=True)
class LaserPeopleConfig:
    """Laser person detection.

    Attributes:
        jump: neighbouring returns farther apart than this start a new segment [m]; a person
            stands this much in front of what is beside them.
        min_width, max_width: a person's extent at scan height, first to last return [m].
        min_points: fewest returns on a person.
        reach: farthest a person is looked for [m] (beyond it a blob has few returns).
        depth: from the segment's centroid to the person's centre, along the ray [m].
        sigma: position uncertainty, each axis [m].
        score: the observations' score (the camera's are the detector's).
    """

    jump: float = 0.15
    min_width: float = 0.05
    max_width: float = 0.45
    min_points: int = 3
    reach: float = 6.0
    depth: float = 0.1
    sigma: float = 0.1
    score: float = 0.5


def laser_people(
    scan: Scan, world_from_laser: Transform, cfg: LaserPeopleConfig = LaserPeopleConfig()
) -> list[PersonObservation]:
    """People in ``scan`` (the laser at ``world_from_laser``), in the world frame."""
    r = np.asarray(scan.ranges, dtype=np.float64)
    n = len(r)
    if n < cfg.min_points:
        return []
    valid = scan.valid
    far = np.where(valid, r, np.inf)  # what a ray beside a segment sees (inf: nothing)
    ang = scan.angles
    hit = np.where(valid, r, 0.0)  # no return: no point (inf · cos 90° would be NaN)
    x, y = hit * np.cos(ang), hit * np.sin(ang)
    # segments: runs of valid returns, broken wherever neighbouring returns jump
    brk = ~valid[:-1] | ~valid[1:] | (np.hypot(np.diff(x), np.diff(y)) > cfg.jump)
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1])
    ends = np.concatenate([starts[1:], [n]]) - 1  # inclusive
    # all segments judged at once (a scan has hundreds); not at either end of the scan
    ok = valid[starts] & (ends - starts + 1 >= cfg.min_points) & (starts > 0) & (ends < n - 1)
    width = np.hypot(x[ends] - x[starts], y[ends] - y[starts])
    ok &= (width >= cfg.min_width) & (width <= cfg.max_width)
    near = np.minimum.reduceat(far, starts)
    ok &= near <= cfg.reach
    beside = np.minimum(far[np.maximum(starts - 1, 0)], far[np.minimum(ends + 1, n - 1)])
    ok &= beside > near + cfg.jump  # standing clear of what is beside it
    if not ok.any():
        return []
    count = (ends - starts + 1)[ok]
    c = np.column_stack([np.add.reduceat(x, starts)[ok], np.add.reduceat(y, starts)[ok]])
    c /= count[:, None]
    c += cfg.depth * c / np.maximum(np.hypot(c[:, 0], c[:, 1]), 1e-9)[:, None]
    xy = world_from_laser.apply(np.column_stack([c, np.zeros(len(c))]))[:, :2]
    cov = np.eye(2) * cfg.sigma**2
    return [PersonObservation(scan.stamp_ns, p, cov, cfg.score) for p in xy]


def fuse(
    camera: list[PersonObservation], laser: list[PersonObservation], fuse_radius: float = 0.5
) -> list[PersonObservation]:
    """The camera's observations and the laser's where the camera saw no one within
    ``fuse_radius`` [m]."""
    if not camera:
        return [*laser]
    seen = np.array([o.xy for o in camera])
    return [
        *camera,
        *(o for o in laser if np.min(np.linalg.norm(seen - o.xy, axis=1)) > fuse_radius),
    ]
