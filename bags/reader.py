"""Reading recordings (ROS 1 ``.bag``, ROS 2 folders with sqlite3 or mcap) into synchronised frames.

>>> with Recording([Path("run.bag")], profile="auto") as rec:
...     for frame in rec.frames():          # RGB-D pairs in time order, with scan and goal
...         pose = rec.tf.lookup("odom", frame.rgbd.camera.frame_id, frame.rgbd.stamp_ns)

Messages stream in the order they were recorded; only a few are buffered (bounded memory).
Malformed messages are skipped and counted in ``Recording.skipped`` with their reason.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from bags.convert import (
    camera_info_to_model,
    compressed_depth_to_array,
    compressed_image_to_rgb,
    depth_to_array,
    image_to_rgb,
    pose_stamped_to_goal,
    scan_to_record,
    stamp_ns,
    tf_to_transforms,
)
from bags.errors import BagError, DecodeError
from calib.camera import CameraModel
from calib.errors import CalibError
from calib.records import RgbdFrame, Scan
from calib.tf import TfBuffer

__all__ = [
    "PROFILES",
    "Goal",
    "Recording",
    "SensorFrame",
    "SyncConfig",
    "TopicMap",
    "decode_pair",
    "feed_tf",
    "resolve_topics",
    "typestore_for",
]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
LASER = "sensor_msgs/msg/LaserScan"
TF = "tf2_msgs/msg/TFMessage"
ODOM = "nav_msgs/msg/Odometry"
POSE = "geometry_msgs/msg/PoseStamped"

_TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


def typestore_for(ros1: bool) -> Any:
    """A rosbags typestore (Noetic or Humble) with tf2_msgs/TFMessage registered for ROS 1."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if TF not in store.types:
        store.register(get_types_from_msg(_TF_MSG, TF))
    return store


@dataclass(frozen=True)
class TopicMap:
    """Which topic carries what; None where the recording has none (required: rgb, depth, info)."""

    rgb: str | None = None
    depth: str | None = None
    camera_info: str | None = None
    scan: str | None = None
    tf: str | None = None
    tf_static: str | None = None
    odom: str | None = None
    goal: str | None = None


PROFILES = {
    "tiago-ros1": TopicMap(
        rgb="/xtion/rgb/image_raw",
        depth="/xtion/depth_registered/image_raw",
        camera_info="/xtion/rgb/camera_info",
        scan="/scan",
        tf="/tf",
        tf_static="/tf_static",
        odom="/mobile_base_controller/odom",
        goal="/move_base_simple/goal",
    ),
    "tiago-ros2": TopicMap(
        rgb="/head_front_camera/rgb/image_raw",
        depth="/head_front_camera/depth_registered/image_raw",
        camera_info="/head_front_camera/rgb/camera_info",
        scan="/scan",
        tf="/tf",
        tf_static="/tf_static",
        odom="/mobile_base_controller/odom",
        goal="/goal_pose",
    ),
}

_REQUIRED = ("rgb", "depth", "camera_info")
_TYPES = {
    "rgb": (IMAGE, COMPRESSED),
    "depth": (IMAGE, COMPRESSED),
    "camera_info": (CAMERA_INFO,),
    "scan": (LASER,),
    "tf": (TF,),
    "tf_static": (TF,),
    "odom": (ODOM,),
    "goal": (POSE,),
}


def _score(role: str, topic: str, msgtype: str, rgb: str | None) -> int | None:
    """How well a topic fits a role (higher is better); None: it does not fit at all."""
    t = topic.lower()
    if msgtype not in _TYPES[role]:
        return None
    if role == "rgb":
        if any(k in t for k in ("depth", "/ir/", "infra", "disparity")):
            return None
        return (
            2 * any(k in t for k in ("rgb", "color", "colour"))
            + (msgtype == IMAGE)
            + ("image_raw" in t or t.endswith("/image"))
        )
    if role == "depth":
        if "depth" not in t:
            return None
        return 2 * ("registered" in t) + (msgtype == IMAGE) + ("raw" in t or t.endswith("/image"))
    if role == "camera_info":
        ns = rgb.rsplit("/", 1)[0] if rgb else ""
        return 2 * (bool(ns) and t.startswith(ns.lower() + "/")) - ("depth" in t)
    if role == "scan":
        return 2 * (t == "/scan") - ("raw" in t)
    if role == "tf":
        return 1 if t == "/tf" else None
    if role == "tf_static":
        return 1 if t == "/tf_static" else None
    if role == "odom":
        return ("odom" in t) + ("mobile_base" in t)
    if role == "goal":
        return 1 if "goal" in t else None
    return None


def resolve_topics(
    available: dict[str, str],
    profile: str = "auto",
    overrides: dict[str, str] | None = None,
    required: Sequence[str] = _REQUIRED,
) -> TopicMap:
    """Pick topics for a recording.

    Args:
        available: topic → message type of every connection in the recording.
        profile: ``auto`` (by message type and name) or one of ``PROFILES``.
        overrides: role → topic, taking precedence (roles are the fields of ``TopicMap``).
        required: roles that must be found.

    Raises:
        BagError: an unknown profile or role, an override or required topic that is missing,
            or an ambiguous choice; the message lists the candidates found in the recording.
    """
    overrides = dict(overrides or {})
    roles = [f.name for f in fields(TopicMap)]
    for role in overrides:
        if role not in roles:
            msg = f"unknown topic role {role!r}; roles: {', '.join(roles)}"
            raise BagError(msg)
    if profile != "auto" and profile not in PROFILES:
        msg = f"unknown profile {profile!r}; choose auto, {', '.join(PROFILES)}"
        raise BagError(msg)
    chosen: dict[str, str | None] = {}
    for role in roles:
        kinds = _TYPES[role]
        candidates = sorted(t for t, ty in available.items() if ty in kinds)
        listing = ", ".join(candidates) or "none"
        if role in overrides:
            topic = overrides[role]
            if topic not in available:
                msg = f"{role} topic {topic} is not in the recording (candidates: {listing})"
                raise BagError(msg)
            chosen[role] = topic
            continue
        if profile != "auto":
            topic = getattr(PROFILES[profile], role)
            if topic in available:
                chosen[role] = topic
                continue
            if role in required:
                msg = (
                    f"profile {profile}: {role} topic {topic} is not in the recording "
                    f"(candidates: {listing}); use --profile auto or name the topic"
                )
                raise BagError(msg)
            chosen[role] = None
            continue
        scored = [
            (s, t)
            for t in candidates
            if (s := _score(role, t, available[t], chosen.get("rgb"))) is not None
        ]
        scored.sort(key=lambda st: (-st[0], st[1]))
        if not scored:
            if role in required:
                msg = f"no {role} topic found (candidates of type {'/'.join(kinds)}: {listing})"
                raise BagError(msg)
            chosen[role] = None
            continue
        if len(scored) > 1 and scored[0][0] == scored[1][0]:
            tied = ", ".join(t for s, t in scored if s == scored[0][0])
            msg = f"ambiguous {role} topic: {tied}; name the one to use"
            raise BagError(msg)
        chosen[role] = scored[0][1]
    return TopicMap(**chosen)


@dataclass(frozen=True)
class SyncConfig:
    """How streams are matched.

    Attributes:
        pair_tolerance_ns: largest stamp difference of an RGB–depth pair (default half a frame
            at 30 Hz); raise it for sensors whose images are not hardware-synchronised.
        scan_tolerance_ns: largest stamp difference between a frame and its scan.
        max_pending: messages buffered per stream before the oldest is given up.
        lookahead_ns: a frame is handed out once the recording has been read this far past its
            stamp, so that TF (interpolated at the image's stamp) and the nearest scan are there.
    """

    pair_tolerance_ns: int = 16_666_667
    scan_tolerance_ns: int = 100_000_000
    max_pending: int = 30
    lookahead_ns: int = 150_000_000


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


class Recording:
    """A recording opened for streaming (a context manager).

    Args:
        paths: one ROS 1 ``.bag`` file or ROS 2 bag folder; several paths are one recording
            split into parts.
        profile: topic profile (``auto`` or one of ``PROFILES``).
        topics: role → topic overrides.
        sync: matching tolerances.
        camera: intrinsics to use instead of the recording's camera_info.
        tf_cache_ns: how much TF history to keep.
        require_camera: demand RGB, depth and camera_info topics (False for lidar-only bags).
    """

    def __init__(
        self,
        paths: Sequence[Path],
        *,
        profile: str = "auto",
        topics: dict[str, str] | None = None,
        sync: SyncConfig = SyncConfig(),
        camera: CameraModel | None = None,
        tf_cache_ns: int = 30_000_000_000,
        require_camera: bool = True,
    ) -> None:
        self.paths = [Path(p) for p in paths]
        self.profile = profile
        self.overrides = topics or {}
        self.sync = sync
        self.camera_override = camera
        self.require_camera = require_camera
        self.tf = TfBuffer(cache_ns=tf_cache_ns)
        self.skipped: Counter[str] = Counter()
        self.topics = TopicMap()
        self._reader: Any = None

    def __enter__(self) -> Recording:
        from rosbags.highlevel import AnyReader

        for p in self.paths:
            if not p.exists():
                msg = f"recording not found: {p}"
                raise BagError(msg)
        ros1 = all(p.is_file() for p in self.paths)
        try:
            self._reader = AnyReader(self.paths, default_typestore=typestore_for(ros1))
            self._reader.open()
        except Exception as err:  # rosbags raises several unrelated types for unreadable input
            msg = f"cannot read {', '.join(map(str, self.paths))}: {err}"
            raise BagError(msg) from err
        available = {c.topic: c.msgtype for c in self._reader.connections}
        required = _REQUIRED if self.require_camera else ()
        try:
            self.topics = resolve_topics(available, self.profile, self.overrides, required)
        except BagError:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def _messages(self, roles: Sequence[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = {getattr(self.topics, r): r for r in roles if getattr(self.topics, r)}
        conns = [c for c in self._reader.connections if c.topic in wanted]
        t = 0
        stream = self._reader.messages(connections=conns)
        while True:
            try:
                conn, t, raw = next(stream)
            except StopIteration:
                return
            except Exception as err:  # a damaged chunk mid-file: stop with a clear error
                msg = f"{', '.join(map(str, self.paths))} is damaged after {t / 1e9:.3f} s: {err}"
                raise BagError(msg) from err
            try:
                msg = self._reader.deserialize(raw, conn.msgtype)
            except Exception:  # a corrupt payload: count it, keep reading
                self.skipped[f"{conn.topic}: undecodable message"] += 1
                continue
            yield wanted[conn.topic], t, msg

    def _feed_tf(self, role: str, msg: Any) -> None:
        feed_tf(self.tf, msg, role == "tf_static", self.skipped)

    def scans(self) -> Iterator[Scan]:
        """Every scan in time order (TF is fed along the way)."""
        for role, _, msg in self._messages(("scan", "tf", "tf_static")):
            if role == "scan":
                try:
                    yield scan_to_record(msg)
                except DecodeError as err:
                    self.skipped[f"scan: {err}"] += 1
            else:
                self._feed_tf(role, msg)

    def frames(self) -> Iterator[SensorFrame]:
        """Synchronised RGB-D frames in time order, with the nearest scan and the current goal."""
        if self.topics.rgb is None:
            msg = "this recording was opened without camera topics"
            raise BagError(msg)
        rgb_q: deque[tuple[int, Any]] = deque()
        depth_q: deque[tuple[int, Any]] = deque()
        scans: deque[Scan] = deque(maxlen=self.sync.max_pending)
        camera = self.camera_override
        goal: Goal | None = None
        last_stamp = -1
        newest_depth = -(2**62)
        clock = -(2**62)  # log time of the newest message read
        tol = self.sync.pair_tolerance_ns
        ahead = max(tol, self.sync.lookahead_ns)

        def ready(final: bool) -> Iterator[SensorFrame]:
            nonlocal last_stamp
            while rgb_q:
                s, rgb_msg = rgb_q[0]
                waiting = newest_depth < s + tol or clock < s + ahead
                if not final and waiting and len(rgb_q) <= self.sync.max_pending:
                    return
                rgb_q.popleft()
                while depth_q and depth_q[0][0] < s - tol:
                    depth_q.popleft()
                if s <= last_stamp:
                    self.skipped["rgb stamp not after the previous frame"] += 1
                    continue
                near = min(depth_q, key=lambda d: abs(d[0] - s), default=None)
                if near is None or abs(near[0] - s) > tol:
                    self.skipped["no depth image within the pairing tolerance"] += 1
                    continue
                if camera is None:
                    self.skipped["no camera_info before the image"] += 1
                    continue
                frame = decode_pair(s, rgb_msg, near[1], camera, self.skipped)
                if frame is None:
                    continue
                last_stamp = s
                scan = min(scans, key=lambda sc: abs(sc.stamp_ns - s), default=None)
                if scan is not None and abs(scan.stamp_ns - s) > self.sync.scan_tolerance_ns:
                    scan = None
                yield SensorFrame(frame, scan, goal)

        roles = ("rgb", "depth", "camera_info", "scan", "tf", "tf_static", "goal")
        for role, t, msg in self._messages(roles):
            clock = max(clock, t)
            try:
                if role in ("tf", "tf_static"):
                    self._feed_tf(role, msg)
                elif role == "camera_info":
                    if self.camera_override is None:
                        camera = camera_info_to_model(msg)
                elif role == "scan":
                    scans.append(scan_to_record(msg))
                elif role == "goal":
                    g = pose_stamped_to_goal(msg)
                    goal = Goal(*g)
                elif role == "rgb":
                    rgb_q.append((stamp_ns(msg.header), msg))
                elif role == "depth":
                    s = stamp_ns(msg.header)
                    depth_q.append((s, msg))
                    newest_depth = max(newest_depth, s)
                    while len(depth_q) > self.sync.max_pending:
                        depth_q.popleft()
            except DecodeError as err:
                self.skipped[f"{role}: {err}"] += 1
                continue
            yield from ready(final=False)
        yield from ready(final=True)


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
    try:
        if hasattr(rgb_msg, "encoding"):
            rgb = image_to_rgb(rgb_msg)
        else:
            rgb = compressed_image_to_rgb(rgb_msg)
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
    return RgbdFrame(stamp, rgb, depth, camera)
