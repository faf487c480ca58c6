"""Pairing colour, depth, camera model, scan and goal into frames: one implementation for
recordings (``bags.reader.Recording``) and live streams (``bags.stream.MessageSync``).

Messages are handed to ``FrameAssembler.add`` in the order they arrive. A colour image waits
until what it needs is *decided*, judged from the header stamps seen so far, never a clock:

- depth: one within the pairing tolerance, and a stamp (of depth, or of any stream) at least
  as late as its distance, so that a later depth image would be farther; without one, until
  the depth stream itself passes the tolerance;
- scan: likewise with the scan tolerance, judged on the newest stamp of any stream (a lidar that
  stopped does not hold frames up); no wait before the first scan ever arrives;
- TF (with ``tf_target``): the camera and the robot can be placed in ``tf_target`` at the image's
  stamp (some TF is stamped ahead of time, so the stamps alone do not say so).

Then ``pair`` builds the ``SensorFrame``. A recording hands frames out in order as they are
decided; a live stream takes the newest decided one and drops older ones. Both therefore pair
a given message sequence identically.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from bags.convert import (
    camera_info_to_model,
    compressed_bytes_to_rgb,
    compressed_depth_to_array,
    depth_to_array,
    image_to_rgb,
    pose_stamped_to_goal,
    scan_to_record,
    stamp_ns,
    tf_to_transforms,
)
from bags.errors import DecodeError
from calib.camera import CameraModel
from calib.errors import CalibError
from calib.records import JPEG_MAGIC, RgbdFrame, Scan
from calib.tf import TfBuffer

__all__ = [
    "ROLES",
    "FrameAssembler",
    "Goal",
    "Pending",
    "SensorFrame",
    "SyncConfig",
    "decode_pair",
    "feed_tf",
]

#: The streams a frame is assembled from (``bags.reader.TopicMap``'s roles but odometry).
ROLES = ("rgb", "depth", "camera_info", "scan", "tf", "tf_static", "goal")

_NEVER = -(2**62)


@dataclass(frozen=True)
class SyncConfig:
    """How streams are matched.

    Attributes:
        pair_tolerance_ns: largest stamp difference of an RGB–depth pair (default half a frame
            at 30 Hz); raise it for sensors whose images are not hardware-synchronised. It is
            not derived from a recording's frame rate: the same value pairs live and replayed
            streams alike (a live stream has no rate to measure before its first frame), and
            half a frame period is just where a late depth image starts pairing with the
            *next* colour image instead of its own (depth 60 ms late at 10 Hz is 40 ms before
            the next colour image: a 50 ms tolerance pairs every image with its neighbour's
            depth). When no image pairs, ``FrameAssembler.pairing_problem`` says by how much
            the stamps miss and which flag to raise.
        scan_tolerance_ns: largest stamp difference between a frame and its scan.
        max_pending: images (and depth images) buffered before the oldest is handed out
            undecided (recordings) or given up (live).
    """

    pair_tolerance_ns: int = 16_666_667
    scan_tolerance_ns: int = 100_000_000
    max_pending: int = 30


@dataclass(frozen=True)
class Goal:
    """A navigation goal: stamp [ns], frame and position (2,) [m]."""

    stamp_ns: int
    frame_id: str
    xy: np.ndarray


@dataclass(frozen=True)
class SensorFrame:
    """One synchronised RGB-D frame with the scan nearest in time and the current goal."""

    rgbd: RgbdFrame
    scan: Scan | None
    goal: Goal | None


@dataclass
class Pending:
    """A colour image waiting for its depth, scan and TF; ``arrived`` in the caller's seconds."""

    stamp: int
    msg: Any
    arrived: float = 0.0


def _nearest_gap(stamps: Any, s: int) -> int | None:
    gaps = [abs(t - s) for t in stamps]
    return min(gaps) if gaps else None


class FrameAssembler:
    """Buffers of the streams and the pairing rules (see the module docstring).

    Args:
        sync: tolerances and buffer sizes.
        tf: the TF buffer fed from ``tf`` and ``tf_static`` messages.
        skipped: where reasons for unused frames and messages are counted.
        camera: intrinsics to use instead of the camera_info stream's.
        tf_target: the frame the camera (and ``robot_frame``) must be placeable in at the
            image's stamp before a frame is decided; None when the pose comes from elsewhere.
        robot_frame: the robot's base frame, placed as well when given.
    """

    def __init__(
        self,
        sync: SyncConfig,
        tf: TfBuffer,
        skipped: Counter[str],
        *,
        camera: CameraModel | None = None,
        tf_target: str | None = None,
        robot_frame: str | None = None,
    ) -> None:
        self.sync, self.tf, self.skipped = sync, tf, skipped
        self.tf_target, self.robot_frame = tf_target, robot_frame
        self.camera_override = camera
        self.camera = camera
        self.rgb: deque[Pending] = deque()
        self.depth: deque[tuple[int, Any]] = deque()
        self.scans: deque[Scan] = deque(maxlen=sync.max_pending)
        self.goal: Goal | None = None
        self.clock = _NEVER  # newest header stamp on the timed streams
        self.newest_depth = _NEVER
        self.newest_scan = _NEVER
        self.last = -1  # stamp of the last frame handed out
        self.paired = 0  # colour images that found their depth image
        # smallest and largest gap [ns] from an unpaired colour image to its nearest depth image
        self.misses: list[int] = []

    def add(self, role: str, msg: Any, arrived: float = 0.0) -> None:
        """Absorb one message; a malformed one is counted in ``skipped``."""
        try:
            if role in ("tf", "tf_static"):
                feed_tf(self.tf, msg, role == "tf_static", self.skipped)
                if role == "tf" and msg.transforms:
                    self.clock = max(self.clock, max(stamp_ns(t.header) for t in msg.transforms))
            elif role == "camera_info":
                if self.camera_override is None:
                    self.camera = camera_info_to_model(msg)
            elif role == "scan":
                scan = scan_to_record(msg)
                self.scans.append(scan)
                self.newest_scan = max(self.newest_scan, scan.stamp_ns)
                self.clock = max(self.clock, scan.stamp_ns)
            elif role == "goal":
                self.goal = Goal(*pose_stamped_to_goal(msg))
            elif role == "rgb":
                s = stamp_ns(msg.header)
                self.rgb.append(Pending(s, msg, arrived))
                self.clock = max(self.clock, s)
            elif role == "depth":
                s = stamp_ns(msg.header)
                self.depth.append((s, msg))
                self.newest_depth = max(self.newest_depth, s)
                self.clock = max(self.clock, s)
                while len(self.depth) > self.sync.max_pending:
                    self.depth.popleft()
            else:
                msg_ = f"unknown role {role!r}; roles: {', '.join(ROLES)}"
                raise ValueError(msg_)
        except DecodeError as err:
            self.skipped[f"{role}: {err}"] += 1

    def restart(self, stamp: int, horizon_ns: int) -> None:
        """Time went back to ``stamp`` (a colour image far older than the last frame): forget
        the waiting colour images and whatever is stamped more than ``horizon_ns`` after it (the
        old time line), but keep the depth images, scans and TF of the new one that came first
        (the streams of a robot or player arrive in no fixed order across topics). Static TF,
        the camera model and the goal stay."""
        end = stamp + horizon_ns
        self.tf.forget_after(end)
        self.rgb.clear()
        self.depth = deque(d for d in self.depth if d[0] <= end)
        self.scans = deque((sc for sc in self.scans if sc.stamp_ns <= end), self.scans.maxlen)
        self.newest_depth = max((d for d, _ in self.depth), default=_NEVER)
        self.newest_scan = max((sc.stamp_ns for sc in self.scans), default=_NEVER)
        self.clock = max(self.newest_depth, self.newest_scan)
        self.last = -1

    def _placeable(self, p: Pending) -> bool:
        if self.tf_target is None:
            return True
        frames = [str(p.msg.header.frame_id).lstrip("/")]
        if self.robot_frame:
            frames.append(self.robot_frame)
        try:
            for f in frames:
                self.tf.lookup(self.tf_target, f, p.stamp)
        except CalibError:  # TF lookup errors, and an empty or bad frame id
            return False
        return True

    def decided(self, p: Pending) -> bool:
        """Whether the depth, scan and TF for ``p`` are known (nothing better can come)."""
        s, clock = p.stamp, self.clock
        tol = self.sync.pair_tolerance_ns
        gap = _nearest_gap((d for d, _ in self.depth), s)
        if gap is None or gap > tol:  # its depth image is still to come
            if self.newest_depth < s + tol:
                return False
        elif self.newest_depth < s + gap and clock < s + gap:
            return False
        if self.newest_scan > _NEVER:  # a lidar is publishing
            stol = self.sync.scan_tolerance_ns
            gap = _nearest_gap((sc.stamp_ns for sc in self.scans), s)
            need = s + (stol if gap is None else min(gap, stol))
            if self.newest_scan < need and clock < need:
                return False
        return self._placeable(p)

    def pairing_problem(self) -> str | None:
        """One line for the user when no colour image found a depth image within the pairing
        tolerance: the smallest gap, the tolerance and the flag that changes it (with the
        value that pairs every image); None when some paired, or no depth image came."""
        if self.paired or not self.misses:
            return None
        lo, hi = self.misses
        need = math.ceil(hi / 100_000) / 10  # [ms], rounded up to 0.1 ms
        return (
            "no colour image paired with a depth image: the smallest colour-depth stamp gap "
            f"was {lo / 1e6:.1f} ms, over the pairing tolerance of "
            f"{self.sync.pair_tolerance_ns / 1e6:.1f} ms; raise it with --pair-tolerance-ms MS "
            f"({need:g} pairs every colour image)"
        )

    def pair(self, p: Pending) -> SensorFrame | None:
        """The frame of colour image ``p``; None, with the reason counted, when it has none."""
        s, tol = p.stamp, self.sync.pair_tolerance_ns
        if s <= self.last:
            self.skipped["rgb stamp not after the previous frame"] += 1
            return None
        near = min(self.depth, key=lambda d: abs(d[0] - s), default=None)
        if near is None or abs(near[0] - s) > tol:
            self.skipped["no depth image within the pairing tolerance"] += 1
            if near is not None:
                gap = abs(near[0] - s)
                lo, hi = self.misses or (gap, gap)
                self.misses = [min(lo, gap), max(hi, gap)]
            return None
        self.paired += 1
        if self.camera is None:
            self.skipped["no camera_info before the image"] += 1
            return None
        rgbd = decode_pair(s, p.msg, near[1], self.camera, self.skipped)
        if rgbd is None:
            return None
        self.last = s
        while self.depth and self.depth[0][0] < s - tol:
            self.depth.popleft()
        scan = min(self.scans, key=lambda sc: abs(sc.stamp_ns - s), default=None)
        if scan is not None and abs(scan.stamp_ns - s) > self.sync.scan_tolerance_ns:
            scan = None
        return SensorFrame(rgbd, scan, self.goal)


def feed_tf(tf: TfBuffer, msg: Any, static: bool, skipped: Counter[str]) -> None:
    """Add a TFMessage's transforms to ``tf``; rejected ones are counted in ``skipped``."""
    for parent, child, stamp, tr in tf_to_transforms(msg):
        try:
            tf.set_transform(parent, child, stamp, tr, static=static)
        except CalibError as err:
            skipped[f"tf: {err}"] += 1


def decode_pair(
    stamp: int, rgb_msg: Any, depth_msg: Any, camera: CameraModel, skipped: Counter[str]
) -> RgbdFrame | None:
    """An RgbdFrame from colour and depth messages (raw or compressed); None, with the reason
    counted in ``skipped``, when they cannot be decoded or their sizes differ."""
    jpeg = None
    try:
        if hasattr(rgb_msg, "encoding"):
            rgb = image_to_rgb(rgb_msg)
        else:
            data = bytes(rgb_msg.data)  # one copy, decoded and kept when it is a JPEG
            rgb = compressed_bytes_to_rgb(data, str(rgb_msg.format))
            jpeg = data if data.startswith(JPEG_MAGIC) else None
        if hasattr(depth_msg, "encoding"):
            depth = depth_to_array(depth_msg)
        else:
            depth = compressed_depth_to_array(depth_msg)
    except DecodeError as err:
        skipped[f"image: {err}"] += 1
        return None
    if rgb.shape[:2] != depth.shape or rgb.shape[:2] != (camera.height, camera.width):
        skipped["image sizes of rgb, depth and camera_info differ"] += 1
        return None
    if not camera.frame_id:
        camera = replace(camera, frame_id=str(rgb_msg.header.frame_id).lstrip("/"))
    return RgbdFrame(stamp, rgb, depth, camera, rgb_jpeg=jpeg)
