"""What the robot senses of the simulated world, fast: people as its head camera's detector
would report them, and its base laser's scan.

``CameraModel`` is the perception pipeline's behaviour reduced to a few numbers: the head
camera's horizontal field of view (TIAGo's Xtion, 63°, as in the sample recording), a reach,
occlusion by people nearer the camera, misses, and floor-position noise sized on the sample
recording (``scripts/bench_perception.py``: median floor error 0.033 m, p90 0.083 m at 640).
The laser is ray-cast (the sample's SICK-like scan: ±110°, 1/3° steps) against the walls and
people's legs, so the tracker clears memories as it does on the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.records import PersonObservation, Scan
from calib.transform import Transform, rpy_to_matrix
from sampleworld.world import LEG_RADIUS, ray_circle

__all__ = ["CameraModel", "LaserModel", "laser_pose"]

LASER_X = 0.202  # the laser's offset in front of the base's centre (TIAGo's base_laser_link) [m]
LASER_Z = 0.0945


@dataclass(frozen=True)
class CameraModel:
    """People as the detector finds them, from the true positions.

    Attributes:
        fov: horizontal field of view [rad].
        near, reach: the nearest and farthest a person is found reliably [m].
        fade: beyond ``reach`` the chance of a miss grows linearly to 1 over this many metres.
        miss: chance of a miss within reach (a frame where the detector scores someone under its
            threshold).
        occluded: a person is hidden when nearer people cover this share of their width.
        body: half width of a person seen from the camera [m].
        sigma: floor-position noise (one axis) at 0 m and its growth per metre of range: at
            1–6 m the radial error's median is 0.025–0.06 m, its p90 0.05–0.10 (the sample:
            0.033 / 0.083 over its people).
    """

    fov: float = math.radians(63.0)
    near: float = 0.5
    reach: float = 7.0
    fade: float = 3.0
    miss: float = 0.02
    occluded: float = 0.6
    body: float = 0.25
    sigma: tuple[float, float] = (0.01, 0.006)

    def observe(
        self,
        people: np.ndarray,
        pose: tuple[float, float, float],
        stamp_ns: int,
        rng: np.random.Generator,
    ) -> list[PersonObservation]:
        """Observations of the people (n, 2) seen from the camera at ``pose`` (x, y, yaw)."""
        return [
            PersonObservation(stamp_ns, xy, np.eye(2) * s**2, 0.9)
            for xy, s in zip(*self._seen(people, pose, rng))
        ]

    def visible(self, people: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
        """Which people are in the field of view, within reach and not occluded (no misses)."""
        people = np.asarray(people, dtype=np.float64).reshape(-1, 2)
        x, y, yaw = pose
        d = people - [x, y]
        r = np.hypot(d[:, 0], d[:, 1])
        bearing = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaw)))
        half = np.arcsin(np.clip(self.body / np.maximum(r, self.body), 0, 1))
        ok = (np.abs(bearing) <= self.fov / 2) & (r >= self.near) & (r <= self.reach + self.fade)
        vis = ok.copy()
        for i in np.flatnonzero(ok):
            lo, hi = bearing[i] - half[i], bearing[i] + half[i]
            cover = []
            for j in np.flatnonzero(ok & (r < r[i])):
                a, b = max(lo, bearing[j] - half[j]), min(hi, bearing[j] + half[j])
                if b > a:
                    cover.append((a, b))
            if cover and _covered(cover) >= self.occluded * (hi - lo):
                vis[i] = False
        return vis

    def _seen(
        self, people: np.ndarray, pose: tuple[float, float, float], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        people = np.asarray(people, dtype=np.float64).reshape(-1, 2)
        vis = self.visible(people, pose)
        r = np.hypot(*(people - pose[:2]).T)
        p_miss = np.clip(self.miss + (r - self.reach) / self.fade, self.miss, 1.0)
        draws = rng.random(len(people))  # one per person whatever happens (reproducible)
        noise = rng.normal(size=(len(people), 2))
        keep = vis & (draws >= p_miss)
        sigma = self.sigma[0] + self.sigma[1] * r
        return people[keep] + noise[keep] * sigma[keep, None], sigma[keep]


def _covered(intervals: list[tuple[float, float]]) -> float:
    """Total length of the union of intervals."""
    total, end = 0.0, -math.inf
    for a, b in sorted(intervals):
        if b <= end:
            continue
        total += b - max(a, end)
        end = b
    return total


def laser_pose(pose: tuple[float, float, float]) -> Transform:
    """World ← laser for the robot at (x, y, yaw)."""
    x, y, yaw = pose
    t = np.array([x + LASER_X * math.cos(yaw), y + LASER_X * math.sin(yaw), LASER_Z])
    return Transform(rpy_to_matrix(0.0, 0.0, yaw), t)


@dataclass(frozen=True)
class LaserModel:
    """The base laser: ±``half_angle``, ``step`` between rays, noise ``sigma`` [m]."""

    half_angle: float = math.radians(110.0)
    step: float = math.radians(1.0 / 3.0)
    range_max: float = 25.0
    sigma: float = 0.01

    def scan(
        self,
        people: np.ndarray,
        walls: np.ndarray,
        pose: tuple[float, float, float],
        stamp_ns: int,
        rng: np.random.Generator,
    ) -> tuple[Scan, Transform]:
        """The scan at ``pose`` against the walls (m, 2, 2) and legs, and world ← laser."""
        tf = laser_pose(pose)
        o = tf.translation[:2]
        n = round(2 * self.half_angle / self.step) + 1
        a_min = -(n - 1) * self.step / 2
        ang = pose[2] + a_min + self.step * np.arange(n)
        d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        r = np.full(n, np.inf)
        if len(walls):
            r = np.minimum(r, _ray_segments(o, d, walls))
        for c in np.asarray(people, dtype=np.float64).reshape(-1, 2):
            if _in_view(c - o, pose[2], self.half_angle):
                r = np.minimum(r, ray_circle(o, d, c, LEG_RADIUS))
        r = r + rng.normal(0.0, self.sigma, size=n)
        r = np.where(r > self.range_max, np.inf, r).astype(np.float32)
        return Scan(stamp_ns, "base_laser_link", a_min, self.step, r, 0.05, self.range_max), tf


def _in_view(rel: np.ndarray, yaw: float, half_angle: float) -> bool:
    """Whether a person's legs at ``rel`` from the laser can meet a ray within ``half_angle``
    of ``yaw`` (with a little to spare); legs around the laser meet none (the ray starts
    inside them)."""
    rho = math.hypot(rel[0], rel[1])
    if rho <= LEG_RADIUS:
        return False
    off = abs(math.remainder(math.atan2(rel[1], rel[0]) - yaw, math.tau))
    return off <= half_angle + math.asin(LEG_RADIUS / rho) + 0.01


def _ray_segments(o: np.ndarray, d: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Range along rays (n, 2) from ``o`` to the nearest of the segments (m, 2, 2)."""
    a = walls[:, 0] - o  # (m, 2)
    e = walls[:, 1] - walls[:, 0]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (n, m)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
        u = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / den
    hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf).min(axis=1)
