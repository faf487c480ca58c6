"""The synthetic TIAGo sample recording: a scripted room with a queue, a group and a passer-by.

Everything is deterministic from a seed. The world is the ``odom`` frame (z up, floor at z = 0):

- a room 15 m × 10 m with a counter; the goal stands in front of the counter;
- a queue of 5 people behind the goal, a group of 3 people talking, one passer-by walking across;
- the robot drives from about 8 m away to 1 m behind the queue's tail, head tilted down 15°;
- while it approaches, the second-to-last person of the queue disappears behind the last one;
  near the end, the group member nearest the robot walks away while the camera looks elsewhere
  (the lidar sees the spot they left).

Each person is a photograph (a ``Sprite``: RGB pixels and a mask, feet at the bottom row) on a
vertical billboard facing the camera, with a body 0.15 m deep in the depth image and legs of
radius ``LEG_RADIUS`` at scan height. RGB and depth are ray-cast through the camera model
(distortion included), so depth is consistent with the geometry; depth noise grows with range².

The ground truth (``/ground_truth/people``, a PoseArray in ``odom`` at every camera stamp) holds
every person in a fixed order (index = person id); ``position.z`` carries the person's height.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bags.errors import BagError
from bags.messages import MessageFactory
from bags.reader import PROFILES, typestore_for
from bags.writer import publish, staging_dir
from calib.camera import CameraModel, depth_sigma
from calib.records import Scan
from calib.transform import Transform, rpy_to_matrix

__all__ = [
    "GROUND_TRUTH_TOPIC",
    "LEG_RADIUS",
    "SAMPLE_VERSION",
    "Actor",
    "SampleWorld",
    "Sprite",
    "ray_circle",
    "read_ground_truth",
    "write_sample",
]

SAMPLE_VERSION = 4  # bump when the recording changes (the demo's cache is keyed by it)
GROUND_TRUTH_TOPIC = "/ground_truth/people"
LEG_RADIUS = 0.15  # legs at scan height, one cylinder per person [m]
BODY_DEPTH = 0.15  # the front of the body is this much nearer than its centre [m]
SEC = 1_000_000_000
T0 = 1_700_000_000 * SEC  # stamp of the first message

ROOM = (-2.0, 13.0, -5.0, 5.0)  # x_min, x_max, y_min, y_max [m]
CEILING = 2.8
COUNTER = (10.4, 11.1, 0.0, 2.4, 1.05)  # x_min, x_max, y_min, y_max, height
GOAL = np.array([9.8, 1.2])
HEAD_TILT = math.radians(15.0)
TORSO_LIFT = 0.15


@dataclass(frozen=True)
class Sprite:
    """A photographed person: ``rgb`` (h, w, 3) uint8, ``mask`` (h, w) bool; feet at the bottom."""

    rgb: np.ndarray
    mask: np.ndarray

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.mask.shape != self.rgb.shape[:2]:
            msg = f"sprite: rgb {self.rgb.shape} and mask {self.mask.shape} do not match"
            raise ValueError(msg)

    @property
    def aspect(self) -> float:
        """Width / height."""
        return self.rgb.shape[1] / self.rgb.shape[0]


@dataclass(frozen=True)
class Actor:
    """A person in the picture: ``path(t) -> xy`` [m] (the script's; a world that places people
    itself overrides ``SampleWorld.people_xy``), height [m], sprite index, role."""

    path: Callable[[float], np.ndarray]
    height: float
    sprite: int
    role: str


def _still(xy: tuple[float, float]) -> Callable[[float], np.ndarray]:
    p = np.array(xy, dtype=np.float64)
    return lambda t: p.copy()


def _walk(a: tuple[float, float], b: tuple[float, float], t_start: float, speed: float):
    """Stand at ``a`` until ``t_start``, walk straight to ``b`` at ``speed``, stay there."""
    a_, b_ = np.array(a, dtype=np.float64), np.array(b, dtype=np.float64)
    duration = float(np.linalg.norm(b_ - a_)) / speed

    def f(t: float) -> np.ndarray:
        s = np.clip((t - t_start) / duration, 0.0, 1.0)
        return a_ + s * (b_ - a_)

    return f


def _bezier(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    s = s[..., None]
    return (
        (1 - s) ** 3 * p[0] + 3 * (1 - s) ** 2 * s * p[1] + 3 * (1 - s) * s**2 * p[2] + s**3 * p[3]
    )


@dataclass(frozen=True)
class TiagoFrames:
    """Frame names of one TIAGo flavour (ROS 1 ``xtion_*``, ROS 2 ``head_front_camera_*``)."""

    camera_link: str
    camera_frame: str
    optical: str

    @classmethod
    def for_ros1(cls, ros1: bool) -> TiagoFrames:
        if ros1:
            return cls("xtion_link", "xtion_rgb_frame", "xtion_rgb_optical_frame")
        return cls(
            "head_front_camera_link",
            "head_front_camera_rgb_frame",
            "head_front_camera_rgb_optical_frame",
        )


def _tr(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0, 0, 0)) -> Transform:
    return Transform(rpy_to_matrix(*rpy), np.array(xyz, dtype=np.float64))


@dataclass
class SampleWorld:
    """The scripted scene and its sensors.

    Args:
        sprites: person photographs (at least one); person k uses ``sprites[k % len]``, mirrored
            for odd k.
        ros1: frame and depth conventions of ROS 1 (16UC1 mm) instead of ROS 2 (32FC1 m).
        seed: seeds the sensor noise.
        duration: seconds of recording.
        rate: camera rate [Hz].
        room: the room's walls (x_min, x_max, y_min, y_max) [m], a box around everything.
        counter: the counter's box (x_min, x_max, y_min, y_max, height) [m], or None.
    """

    sprites: list[Sprite]
    ros1: bool = False
    seed: int = 0
    duration: float = 24.0
    rate: float = 10.0
    room: tuple[float, float, float, float] = ROOM
    counter: tuple[float, float, float, float, float] | None = COUNTER
    camera: CameraModel = field(init=False)
    people: list[Actor] = field(init=False)

    def __post_init__(self) -> None:
        if not self.sprites:
            msg = "the sample needs at least one person sprite"
            raise ValueError(msg)
        self.frames = TiagoFrames.for_ros1(self.ros1)
        fx = 320.0 / math.tan(math.radians(63.0) / 2.0)  # 63° horizontal field of view
        self.camera = CameraModel(
            640,
            480,
            np.array([[fx, 0.0, 319.5], [0.0, fx, 239.5], [0.0, 0.0, 1.0]]),
            np.array([0.035, -0.08, 0.0006, -0.0004, 0.0]),
            "plumb_bob",
            self.frames.optical,
        )
        self._rays = self._pixel_rays()
        self.people = self._script()
        self._drive()

    def _drive(self) -> None:
        """The robot's path: a cubic Bézier from the start to 1 m behind the tail, arc-length
        timed."""
        tail = self.people[4].path(0.0)
        back = tail - self.people[3].path(0.0)
        back /= np.linalg.norm(back)
        end = tail + 1.0 * back
        start = np.array([-1.6, -3.6])
        ctrl = np.array([start, start + np.array([3.2, 0.0]), end + 2.8 * back, end])
        s = np.linspace(0.0, 1.0, 2001)
        pts = _bezier(ctrl, s)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self._ctrl, self._s, self._arc = ctrl, s, arc
        self.path_length = float(arc[-1])

    # --- the script ------------------------------------------------------------------------

    def _script(self) -> list[Actor]:
        rng = np.random.default_rng(7)  # fixed layout, independent of the noise seed
        people: list[Actor] = []
        # queue: from the goal back towards -x, bending slightly, spacing 0.75-0.95 m
        heading = math.radians(188.0)
        p = GOAL.copy()
        for _ in range(5):
            heading += math.radians(rng.uniform(-4.0, 4.0))
            p = p + rng.uniform(0.75, 0.95) * np.array([math.cos(heading), math.sin(heading)])
            people.append(Actor(_still(tuple(p)), rng.uniform(1.62, 1.85), len(people), "queue"))
        # group of three talking, left of the robot's final position, clear of the queue's
        # entrance; the member nearest the robot's final heading walks away at 20 s
        centre = np.array([5.4, 4.0])
        for k, ang in enumerate((200.0, 320.0, 80.0)):
            xy = centre + 0.62 * np.array(
                [math.cos(math.radians(ang)), math.sin(math.radians(ang))]
            )
            path = _walk(tuple(xy), (9.5, 4.2), 20.0, 0.9) if k == 1 else _still(tuple(xy))
            people.append(
                Actor(path, rng.uniform(1.62, 1.85), len(people), "leaver" if k == 1 else "group")
            )
        # passer-by walking across the room in front of the robot
        people.append(
            Actor(_walk((7.8, -4.4), (2.6, 4.4), 3.0, 0.8), 1.75, len(people), "passer-by")
        )
        return people

    def stamps(self) -> np.ndarray:
        """Camera stamps [ns]."""
        n = round(self.duration * self.rate)
        return T0 + np.round(np.arange(n) * SEC / self.rate).astype(np.int64)

    def _t(self, ns: int) -> float:
        return (ns - T0) / SEC

    def people_xy(self, ns: int) -> np.ndarray:
        """(n, 2) positions of every person at ``ns`` [m, odom]."""
        t = self._t(ns)
        return np.array([p.path(t) for p in self.people])

    def heights(self) -> np.ndarray:
        return np.array([p.height for p in self.people])

    def roles(self) -> list[str]:
        return [p.role for p in self.people]

    def robot_pose(self, ns: int) -> tuple[np.ndarray, float]:
        """Robot (x, y) and yaw at ``ns``: still for 2 s, a smooth drive, still for the last 2 s."""
        t = self._t(ns)
        t_drive = self.duration - 4.0
        u = np.clip((t - 2.0) / t_drive, 0.0, 1.0)
        frac = u * u * (3.0 - 2.0 * u)  # smoothstep: starts and stops gently
        s = float(np.interp(frac * self.path_length, self._arc, self._s))
        xy = _bezier(self._ctrl, np.array(s))
        eps = 1e-3
        a, b = (
            _bezier(self._ctrl, np.array(max(s - eps, 0.0))),
            _bezier(self._ctrl, np.array(min(s + eps, 1.0))),
        )
        return xy, math.atan2(b[1] - a[1], b[0] - a[0])

    # --- TF ---------------------------------------------------------------------------------

    def static_transforms(self) -> list[tuple[str, str, Transform]]:
        f = self.frames
        return [
            ("base_footprint", "base_link", _tr((0.0, 0.0, 0.0985))),
            ("base_link", "torso_fixed_link", _tr((-0.062, 0.0, 0.193))),
            ("base_link", "base_laser_link", _tr((0.202, 0.0, -0.004))),
            ("head_2_link", f.camera_link, _tr((0.066, 0.0, 0.118))),
            (f.camera_link, f.camera_frame, _tr((0.0, -0.022, 0.0))),
            (f.camera_frame, f.optical, _tr((0.0, 0.0, 0.0), (-math.pi / 2, 0.0, -math.pi / 2))),
        ]

    def dynamic_transforms(self, ns: int) -> list[tuple[str, str, Transform]]:
        xy, yaw = self.robot_pose(ns)
        return [
            ("odom", "base_footprint", _tr((xy[0], xy[1], 0.0), (0.0, 0.0, yaw))),
            ("torso_fixed_link", "torso_lift_link", _tr((0.0, 0.0, 0.597 + TORSO_LIFT))),
            ("torso_lift_link", "head_1_link", _tr((0.182, 0.0, 0.0))),
            ("head_1_link", "head_2_link", _tr((0.005, 0.0, 0.098), (0.0, HEAD_TILT, 0.0))),
        ]

    def _chain(self, ns: int, child: str) -> Transform:
        """odom ← child by walking the tree (the truth the TF messages encode)."""
        edges = {c: (p, tr) for p, c, tr in self.static_transforms() + self.dynamic_transforms(ns)}
        out = Transform.identity()
        frame = child
        while frame != "odom":
            parent, tr = edges[frame]
            out = tr @ out
            frame = parent
        return out

    def camera_pose(self, ns: int) -> Transform:
        """odom ← camera optical frame."""
        return self._chain(ns, self.frames.optical)

    def laser_pose(self, ns: int) -> Transform:
        return self._chain(ns, "base_laser_link")

    # --- rendering --------------------------------------------------------------------------

    def _pixel_rays(self) -> np.ndarray:
        """(H*W, 3) rays (x/z, y/z, 1) in the optical frame, through the distorted pixels."""
        cam = self.camera
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        px = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
        xy = cam.undistort_points(px)
        return np.hstack([xy, np.ones((len(xy), 1))])

    def render(self, ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Noise-free RGB (H, W, 3) uint8, depth z (H, W) float32 [m], and per person the visible
        and unoccluded pixel counts (n,), (n,) (unoccluded: as if no other person stood there)."""
        cam = self.camera
        pose = self.camera_pose(ns)
        R, o = pose.rotation, pose.translation
        d = self._rays @ R.T  # world direction per pixel, scaled so that s = optical z
        z, rgb = _background(o, d, self.room, self.counter)
        z_room = z.copy()
        people = self.people_xy(ns)
        n = len(people)
        owner = np.full(len(d), -1, dtype=np.int32)
        alone = np.zeros(n, dtype=np.int64)
        for k, (xy, person) in enumerate(zip(people, self.people)):
            hit = self._billboard(k, xy, person, pose, d)
            if hit is None:
                continue
            idx, depth, colour = hit
            alone[k] = int(np.count_nonzero(depth < z_room[idx]))
            nearer = depth < z[idx]
            idx, depth, colour = idx[nearer], depth[nearer], colour[nearer]
            z[idx] = depth
            rgb[idx] = colour
            owner[idx] = k
        visible = np.bincount(owner[owner >= 0], minlength=n)
        shape = (cam.height, cam.width)
        return (
            rgb.reshape(*shape, 3),
            z.reshape(shape).astype(np.float32),
            visible,
            alone,
        )

    def _billboard(
        self, k: int, xy: np.ndarray, person: Actor, pose: Transform, d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Pixels (flat indices), depth and colour where person ``k`` covers the image."""
        o = pose.translation
        sprite = self.sprites[person.sprite % len(self.sprites)]
        mirrored = k % 2 == 1
        to_cam = o[:2] - xy
        dist = float(np.linalg.norm(to_cam))
        if dist < 0.3:
            return None
        nrm = np.array([to_cam[0], to_cam[1], 0.0]) / dist
        lat = np.array([-nrm[1], nrm[0], 0.0])
        height = person.height
        width = height * sprite.aspect
        # pixels whose ray can hit the billboard: project its corners, add a margin
        corners = np.array(
            [
                [xy[0], xy[1], 0.0] + lat * sl * width / 2 + [0, 0, h]
                for sl in (-1, 1)
                for h in (0, height)
            ]
        )
        cam_pts = (corners - o) @ pose.rotation
        if np.any(cam_pts[:, 2] <= 0.05):
            return None
        uv = cam_pts[:, :2] / cam_pts[:, 2:3] * np.diag(self.camera.K)[:2] + self.camera.K[:2, 2]
        lo = np.floor(uv.min(axis=0)).astype(int) - 12
        hi = np.ceil(uv.max(axis=0)).astype(int) + 12
        w, h = self.camera.width, self.camera.height
        if hi[0] < 0 or hi[1] < 0 or lo[0] >= w or lo[1] >= h:
            return None
        lo, hi = np.maximum(lo, 0), np.minimum(hi, [w - 1, h - 1])
        cols, rows = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        idx = (rows * w + cols).ravel()
        dd = d[idx]
        centre = np.array([xy[0], xy[1], 0.0])
        denom = dd @ nrm
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((centre - o) @ nrm) / denom
        p = o + s[:, None] * dd
        lateral = (p - centre) @ lat
        up = p[:, 2]
        sh, sw = sprite.mask.shape
        c = ((lateral / width + 0.5) * sw).astype(np.int64)
        r = ((1.0 - up / height) * sh).astype(np.int64)
        ok = (s > 0) & (c >= 0) & (c < sw) & (r >= 0) & (r < sh)
        if mirrored:
            c = sw - 1 - c
        idx, s, lateral, r, c = idx[ok], s[ok], lateral[ok], r[ok], c[ok]
        inside = sprite.mask[r, c]
        idx, s, lateral, r, c = idx[inside], s[inside], lateral[inside], r[inside], c[inside]
        if len(idx) == 0:
            return None
        # a rounded body: the middle of the silhouette bulges towards the camera
        depth = s - BODY_DEPTH * np.sqrt(np.clip(1.0 - (2.0 * lateral / width) ** 2, 0.0, 1.0))
        return idx, depth, sprite.rgb[r, c]

    def sensor_frame(self, ns: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """RGB with sensor noise, depth z with range-dependent noise and invalid pixels (NaN)."""
        rgb, z, _, _ = self.render(ns)
        return _noisy_rgb(rgb, rng), _noisy_depth(z, rng)

    def visibility(self, ns: int) -> tuple[np.ndarray, np.ndarray]:
        """Per person: visible pixels, and pixels it would cover with no other person there."""
        _, _, visible, alone = self.render(ns)
        return visible, alone

    def fully_in_view(self, ns: int, min_visible: float = 0.9) -> np.ndarray:
        """Per person: feet and head inside the image and ≥ ``min_visible`` of the silhouette
        unoccluded by other people."""
        visible, alone = self.visibility(ns)
        inside = self._head_and_feet_inside(ns)
        return inside & (alone > 0) & (visible >= min_visible * np.maximum(alone, 1))

    def _head_and_feet_inside(self, ns: int) -> np.ndarray:
        pose = self.camera_pose(ns).inverse()
        cam = self.camera
        out = np.zeros(len(self.people), dtype=bool)
        for k, (xy, h) in enumerate(zip(self.people_xy(ns), self.heights())):
            local = pose.apply(np.array([[xy[0], xy[1], 0.0], [xy[0], xy[1], h]]))
            if np.any(local[:, 2] < 0.3):
                continue
            uv = cam.project(local)
            out[k] = bool(np.all((uv >= 0) & (uv < [cam.width, cam.height])))
        return out

    # --- lidar ------------------------------------------------------------------------------

    def scan(self, ns: int, rng: np.random.Generator) -> Scan:
        """A SICK-like scan: ±110°, 0.33° steps, 0.05-25 m, against walls, counter and legs."""
        pose = self.laser_pose(ns)
        o = pose.translation[:2]
        yaw = math.atan2(pose.rotation[1, 0], pose.rotation[0, 0])
        inc = math.radians(1.0 / 3.0)
        n = round(math.radians(220.0) / inc) + 1
        a_min = -(n - 1) * inc / 2.0
        ang = yaw + a_min + inc * np.arange(n)
        d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        r = _ray_boxes_2d(o, d, self.room, self.counter)
        for xy in self.people_xy(ns):
            r = np.minimum(r, ray_circle(o, d, xy, LEG_RADIUS))
        r = r + rng.normal(0.0, 0.01, size=r.shape)
        r = np.where(r > 25.0, np.inf, r).astype(np.float32)
        return Scan(ns, "base_laser_link", a_min, inc, r, 0.05, 25.0)


def _background(
    o: np.ndarray,
    d: np.ndarray,
    room: tuple[float, float, float, float] = ROOM,
    counter: tuple[float, float, float, float, float] | None = COUNTER,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth (s along the rays) and colour of the room: floor, walls, ceiling and counter."""
    d = d.astype(np.float32)
    dx, dy, dz = (np.ascontiguousarray(d[:, i]) for i in range(3))
    ox, oy, oz = (np.float32(v) for v in o)
    with np.errstate(divide="ignore", invalid="ignore"):
        # inside a box every ray leaves through one of three planes: min over the axes
        t_z = np.where(dz < 0, -oz / dz, (np.float32(CEILING) - oz) / dz)
        t_x = np.where(dx > 0, (np.float32(room[1]) - ox) / dx, (np.float32(room[0]) - ox) / dx)
        t_y = np.where(dy > 0, (np.float32(room[3]) - oy) / dy, (np.float32(room[2]) - oy) / dy)
        t_z[~np.isfinite(t_z)] = np.inf
        t_x[~np.isfinite(t_x)] = np.inf
        t_y[~np.isfinite(t_y)] = np.inf
        s = np.minimum(np.minimum(t_z, t_x), t_y)
        # kind: 0 floor, 1 ceiling, 2 wall at constant x, 3 wall at constant y, 4 counter
        kind = np.where(s == t_z, np.where(dz < 0, 0, 1), np.where(s == t_x, 2, 3)).astype(np.int8)
        if counter is not None:
            lo = np.array([counter[0], counter[2], 0.0], np.float32)
            hi = np.array([counter[1], counter[3], counter[4]], np.float32)
            inv = 1.0 / d
            t1, t2 = (lo - o.astype(np.float32)) * inv, (hi - o.astype(np.float32)) * inv
            tn = np.nanmax(np.minimum(t1, t2), axis=1)
            tf = np.nanmin(np.maximum(t1, t2), axis=1)
    box = (tn <= tf) & (tn > 0) & (tn < s) if counter is not None else np.zeros(len(s), dtype=bool)
    if counter is not None:
        s[box] = tn[box]
        kind[box] = 4
    px, py, pz = ox + s * dx, oy + s * dy, oz + s * dz
    rgb = np.empty((len(d), 3), dtype=np.float32)
    # floor: 0.6 m tiles with dark grout
    f = kind == 0
    fx, fy = px[f] / 0.6, py[f] / 0.6
    checker = ((np.floor(fx) + np.floor(fy)) % 2) > 0
    grout = (np.abs(fx - np.round(fx)) < 0.03) | (np.abs(fy - np.round(fy)) < 0.03)
    tile = np.where(checker[:, None], [[182, 172, 150]], [[160, 150, 130]])
    rgb[f] = np.where(grout[:, None], [[95, 90, 85]], tile)
    rgb[kind == 1] = [235, 235, 230]
    # walls: pale paint in vertical panels, a dark skirting board
    for k, along, colour in ((2, py, (200, 205, 190)), (3, px, (190, 200, 214))):
        w = kind == k
        panel = 0.92 + 0.08 * (np.floor(along[w] / 1.2) % 2)
        c = np.asarray(colour, np.float32) * panel[:, None]
        rgb[w] = np.where((pz[w] < 0.12)[:, None], [[110, 95, 80]], c)
    # the counter: wood grain
    grain = 0.85 + 0.15 * np.sin(px[box] * 40.0 + pz[box] * 6.0)
    rgb[box] = np.array([150, 100, 60], np.float32) * grain[:, None]
    shade = 1.0 / (1.0 + 0.02 * np.minimum(s, 30.0))  # far things a little darker
    return s.astype(np.float64), np.clip(rgb * shade[:, None], 0, 255).astype(np.uint8)


def _noisy_rgb(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    noise = rng.standard_normal(size=rgb.shape, dtype=np.float32) * 2.5
    return np.clip(rgb + noise, 0, 255).astype(np.uint8)


def _noisy_depth(z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    out = z + rng.standard_normal(size=z.shape, dtype=np.float32) * depth_sigma(z)
    # invalid: out of range, shadows at depth edges, random dropouts
    edge = np.zeros_like(z, dtype=bool)
    jump = np.abs(np.diff(z, axis=1)) > 0.05 * z[:, 1:]
    edge[:, 1:] |= jump
    edge[:, :-1] |= jump
    bad = (z < 0.4) | (z > 8.0) | edge | (rng.random(z.shape) < 0.01)
    out[bad] = np.nan
    return out.astype(np.float32)


def _ray_boxes_2d(
    o: np.ndarray,
    d: np.ndarray,
    room: tuple[float, float, float, float] = ROOM,
    counter: tuple[float, float, float, float, float] | None = COUNTER,
) -> np.ndarray:
    """Range to the room's walls (from inside) and the counter (from outside)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[:, 0] > 0, (room[1] - o[0]) / d[:, 0], (room[0] - o[0]) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (room[3] - o[1]) / d[:, 1], (room[2] - o[1]) / d[:, 1])
        r = np.fmin(tx, ty)
        if counter is None:
            return r
        lo, hi = np.array([counter[0], counter[2]]), np.array([counter[1], counter[3]])
        t1, t2 = (lo - o) / d, (hi - o) / d
        tn = np.nanmax(np.minimum(t1, t2), axis=1)
        tf = np.nanmin(np.maximum(t1, t2), axis=1)
    box = (tn <= tf) & (tn > 0)
    return np.where(box, np.minimum(r, tn), r)


def ray_circle(o: np.ndarray, d: np.ndarray, c: np.ndarray, radius: float) -> np.ndarray:
    """Range along unit rays ``d`` from ``o`` to a circle; inf where missed."""
    oc = c - o
    b = d @ oc
    disc = b * b - (oc @ oc - radius * radius)
    t = b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def _schedule(world: SampleWorld) -> Iterator[tuple[str | None, int, str]]:
    """(topic, stamp_ns, kind) of every message in time order."""
    profile = PROFILES["tiago-ros1" if world.ros1 else "tiago-ros2"]
    stamps = world.stamps()
    end = int(stamps[-1])
    events: list[tuple[int, int, str | None, str]] = [
        (T0 - SEC // 10, 0, profile.tf_static, "static")
    ]
    events.append((T0 - SEC // 20, 1, profile.goal, "goal"))
    tf_period = SEC // 20
    events += [
        (int(t), 2, profile.tf, "tf") for t in range(T0 - SEC // 10, end + tf_period, tf_period)
    ]
    events += [(int(t), 3, profile.odom, "odom") for t in range(T0, end + tf_period, tf_period)]
    scan_offset = 37 * SEC // 1000
    events += [(int(t) + scan_offset, 4, profile.scan, "scan") for t in stamps]
    events += [(int(t), 5, "frame", "frame") for t in stamps]
    events.sort()
    yield from ((topic, t, kind) for t, _, topic, kind in events)


def write_sample(
    out: Path,
    sprites: list[Sprite],
    *,
    ros1: bool = False,
    force: bool = False,
    seed: int = 0,
    duration: float = 24.0,
    progress: bool = True,
    rate: float = 10.0,
) -> Path:
    """Write the sample recording to ``out`` (a ROS 2 bag folder, or a ROS 1 ``.bag`` file),
    its camera at ``rate`` Hz (the scan follows each image by 37 ms; TF at 20 Hz).

    Written under a temporary name beside ``out`` and renamed when complete.

    Raises:
        BagError: ``out`` exists and ``force`` is not set.
    """
    from tqdm import tqdm

    out = Path(out)
    if out.exists() and not force:
        msg = f"{out} exists; pass --force to replace it"
        raise BagError(msg)
    world = SampleWorld(sprites, ros1=ros1, seed=seed, duration=duration, rate=rate)
    store = typestore_for(ros1)
    f = MessageFactory(store, ros1)
    profile = PROFILES["tiago-ros1" if ros1 else "tiago-ros2"]
    stage = staging_dir(out)
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    tmp = stage / out.name
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(tmp)
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        writer = Writer2(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
    rng = np.random.default_rng(seed)
    conns: dict[str, Any] = {}
    optical = world.frames.optical

    def put(topic: str | None, ns: int, msg: Any) -> None:
        assert topic is not None  # the TIAGo profiles name every role
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=store)
        writer.write(conns[topic], ns, f.serialize(msg))

    stamps = world.stamps()
    bar = tqdm(total=len(stamps), unit="frame", desc=f"sample {out.name}", disable=not progress)
    try:
        with writer:
            for topic, ns, kind in _schedule(world):
                if kind == "static":
                    put(topic, ns, f.tf([(p, c, ns, tr) for p, c, tr in world.static_transforms()]))
                elif kind == "goal":
                    put(
                        topic,
                        ns,
                        f.pose_stamped(ns, "odom", Transform(np.eye(3), np.array([*GOAL, 0.0]))),
                    )
                elif kind == "tf":
                    put(
                        topic,
                        ns,
                        f.tf([(p, c, ns, tr) for p, c, tr in world.dynamic_transforms(ns)]),
                    )
                elif kind == "odom":
                    put(topic, ns, _odometry(f, world, ns))
                elif kind == "scan":
                    put(topic, ns, f.scan(world.scan(ns, rng)))
                else:
                    rgb, z = world.sensor_frame(ns, rng)
                    put(profile.camera_info, ns, f.camera_info(ns, world.camera))
                    put(profile.rgb, ns, f.image(ns, optical, rgb, "rgb8"))
                    if ros1:
                        mm = np.where(np.isfinite(z), np.round(z * 1000.0), 0).astype(np.uint16)
                        put(profile.depth, ns, f.image(ns, optical, mm, "16UC1"))
                    else:
                        put(profile.depth, ns, f.image(ns, optical, z, "32FC1"))
                    poses = np.column_stack([world.people_xy(ns), world.heights()])
                    put(GROUND_TRUTH_TOPIC, ns, f.pose_array(ns, "odom", poses))
                    bar.update(1)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    finally:
        bar.close()
    publish(stage, out)
    return out


def _odometry(f: MessageFactory, world: SampleWorld, ns: int) -> Any:
    xy, yaw = world.robot_pose(ns)
    dt = SEC // 100
    xy2, yaw2 = world.robot_pose(ns + dt)
    v = (xy2 - xy) / (dt / SEC)
    c, s = math.cos(yaw), math.sin(yaw)
    body = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], 0.0])
    wz = math.remainder(yaw2 - yaw, 2 * math.pi) / (dt / SEC)
    pose = Transform(rpy_to_matrix(0.0, 0.0, yaw), np.array([xy[0], xy[1], 0.0]))
    return f.odometry(ns, "odom", "base_footprint", pose, body, np.array([0.0, 0.0, wz]))


def read_ground_truth(path: Path) -> dict[int, np.ndarray]:
    """``/ground_truth/people`` of a sample recording: stamp_ns → (n, 3) x, y [m, odom], height."""
    from rosbags.highlevel import AnyReader

    from bags.reader import typestore_for as _store

    path = Path(path)
    out: dict[int, np.ndarray] = {}
    with AnyReader([path], default_typestore=_store(path.suffix == ".bag")) as reader:
        conns = [c for c in reader.connections if c.topic == GROUND_TRUTH_TOPIC]
        if not conns:
            msg = f"{path} has no {GROUND_TRUTH_TOPIC}: not a socialnav sample recording"
            raise BagError(msg)
        for conn, _, raw in reader.messages(connections=conns):
            people: Any = reader.deserialize(raw, conn.msgtype)
            ns = people.header.stamp.sec * SEC + people.header.stamp.nanosec
            out[ns] = np.array([[p.position.x, p.position.y, p.position.z] for p in people.poses])
    return out
