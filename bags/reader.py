"""Reading recordings (ROS 1 ``.bag``, ROS 2 folders with sqlite3 or mcap) into synchronised frames.

>>> with Recording([Path("run.bag")], profile="auto") as rec:
...     for frame in rec.frames():          # RGB-D pairs in time order, with scan and goal
...         pose = rec.tf.lookup("odom", frame.rgbd.camera.frame_id, frame.rgbd.stamp_ns)

Messages stream in the order they were recorded; only a few are buffered (bounded memory).
Malformed messages are skipped and counted in ``Recording.skipped`` with their reason.

A recording cut short or damaged (no ``metadata.yaml``, an mcap without its summary, a ROS 1 bag
never indexed or cut mid-chunk, a chunk that does not decompress) is read up to the damage
(``bags.recover``): ``Recording.recovery`` says how much, and one ``RecoveredWarning`` tells the
user. A chunk found damaged only while streaming (the index was intact) is skipped the same way,
and the stream goes on after it.
"""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bags.convert import scan_to_record
from bags.errors import BagError, DecodeError
from bags.frames import (
    ROLES,
    FrameAssembler,
    Goal,
    SensorFrame,
    SyncConfig,
    decode_pair,
    feed_tf,
)
from calib.camera import CameraModel
from calib.records import Scan
from calib.tf import TfBuffer

if TYPE_CHECKING:
    from bags.recover import Recovery

__all__ = [
    "PROFILES",
    "ROLES",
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
        tf_target: hand a frame out once TF places its camera (and ``robot_frame``) in this
            frame at its stamp (None: the camera pose comes from a calibration).
        robot_frame: the robot's base frame.

    Attributes:
        recovery: None for an intact recording; for one read up to its damage (or without its
            metadata), how much was read and why (``bags.recover.Recovery``), set on opening or,
            for a chunk found damaged while streaming, then.
        pairing_note: after ``frames()``, when no colour image found a depth image within the
            pairing tolerance: one line with the smallest gap, the tolerance and the flag
            (``FrameAssembler.pairing_problem``); None otherwise.
        skipped: reasons frames or messages were not used, counted.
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
        tf_target: str | None = None,
        robot_frame: str | None = None,
    ) -> None:
        self.paths = [Path(p) for p in paths]
        self.profile = profile
        self.overrides = topics or {}
        self.sync = sync
        self.camera_override = camera
        self.require_camera = require_camera
        self.tf_target, self.robot_frame = tf_target, robot_frame
        self.time_jumps = 0  # a recording is read in time order: stamps going back are skipped
        self.tf = TfBuffer(cache_ns=tf_cache_ns)
        self.skipped: Counter[str] = Counter()
        self.topics = TopicMap()
        self.recovery: Recovery | None = None
        self.pairing_note: str | None = None
        self._reader: Any = None
        self._ros1 = all(p.is_file() for p in self.paths)
        self._scanned = False  # the reader is on indexes rebuilt by reading every file through

    @property
    def name(self) -> str:
        """What messages about the recording call it (its first part's name)."""
        more = len(self.paths) - 1
        return self.paths[0].name + (f" (+{more} parts)" if more else "")

    @property
    def duration_s(self) -> float | None:
        """Seconds from its first message to its last (what was recovered, when damaged), while
        open; None when the reader cannot tell."""
        if self.recovery is not None:
            return float(self.recovery.seconds)
        try:
            return float(self._reader.duration) / 1e9
        except Exception:  # rosbags' readers differ in what they know
            return None

    @property
    def _where(self) -> str:
        return ", ".join(map(str, self.paths))

    def __enter__(self) -> Recording:
        from rosbags.highlevel import AnyReader

        for p in self.paths:
            if not p.exists():
                msg = f"recording not found: {p}"
                raise BagError(msg)
        self._store = typestore_for(self._ros1)
        try:
            self._reader = AnyReader(self.paths, default_typestore=self._store)
            self._reader.open()
        except Exception as err:  # rosbags raises several unrelated types for unreadable input
            self._reader = None
            from bags.recover import is_damage

            if not is_damage(err):
                raise  # a bug, not a damaged recording
            self._recover(err, scan=False)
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

    def _recover(self, cause: Exception, *, scan: bool) -> None:
        """Open what is readable (``bags.recover``), tell the user once, or raise."""
        from bags.recover import NothingRecoveredError, RecoveredWarning, open_recovered

        totals = None
        if self._reader is not None:  # read through its intact index up to a damaged chunk
            try:
                totals = (self._reader.message_count, self._reader.duration)
            except Exception:  # rosbags' readers differ in what they know
                totals = None
            self._reader.close()
            self._reader = None
        try:
            self._reader, self.recovery = open_recovered(
                self.paths,
                self._store,
                ros1=all(p.suffix == ".bag" for p in self.paths),  # as AnyReader tells them
                scan=scan,
                cause=str(cause).rstrip("."),
                totals=totals,
            )
        except NothingRecoveredError as err:
            msg = f"cannot read {self._where}: {err}"
            raise BagError(msg) from cause
        except BagError as err:  # not a recording at all: what the ordinary reader said
            msg = f"cannot read {self._where}: {cause}"
            raise BagError(msg) from err
        self._scanned = scan
        warnings.warn(self.recovery.describe(self.name), RecoveredWarning, stacklevel=3)

    def _stream(self, wanted: dict[str, str]) -> Iterator[tuple[Any, int, bytes]]:
        conns = [c for c in self._reader.connections if c.topic in wanted]
        return iter(self._reader.messages(connections=conns)) if conns else iter(())

    def _messages(self, roles: Sequence[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = {getattr(self.topics, r): r for r in roles if getattr(self.topics, r)}
        t = 0
        last, same = -1, 0  # the last stamp handed out, and how many messages had it
        resume: list[int] | None = None  # [stamp, count] to skip up to after a recovery
        stream = self._stream(wanted)
        while True:
            try:
                conn, t, raw = next(stream)
            except StopIteration:
                return
            except Exception as err:  # a damaged chunk mid-file
                from bags.recover import is_damage

                if not is_damage(err):
                    raise  # a bug, not a damaged recording
                if self._scanned:  # the rebuilt index failed too: stop with a clear error
                    msg = f"{self._where} is damaged after {t / 1e9:.3f} s: {err}"
                    raise BagError(msg) from err
                # read the files through, leaving the damaged chunks out; the rebuilt index
                # orders messages as the intact one did, so skip those handed out already
                self._recover(err, scan=True)
                stream = self._stream(wanted)
                resume = [last, same]
                continue
            if resume is not None:
                if t < resume[0] or (t == resume[0] and resume[1] > 0):
                    resume[1] -= t == resume[0]
                    continue
                resume = None
            last, same = t, same + 1 if t == last else 1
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
        """Synchronised RGB-D frames in time order, with the nearest scan and the current goal
        (paired by ``bags.frames.FrameAssembler``, as live streams are)."""
        if self.topics.rgb is None:
            msg = "this recording was opened without camera topics"
            raise BagError(msg)
        asm = FrameAssembler(
            self.sync,
            self.tf,
            self.skipped,
            camera=self.camera_override,
            tf_target=self.tf_target,
            robot_frame=self.robot_frame,
        )
        queue = asm.rgb
        for role, _, msg in self._messages(ROLES):
            asm.add(role, msg)
            while queue and (len(queue) > self.sync.max_pending or asm.decided(queue[0])):
                frame = asm.pair(queue.popleft())
                if frame is not None:
                    yield frame
        if queue and self.recovery is not None and self.recovery.cut_short:
            # what these wait for was lost where the recording was cut short: pairing them
            # with what came before would not give the frames the intact recording gives
            self.skipped["frame waiting for data lost where the recording was cut short"] += len(
                queue
            )
            queue.clear()
        while queue:
            frame = asm.pair(queue.popleft())
            if frame is not None:
                yield frame
        self.pairing_note = asm.pairing_problem()
