"""Synchronising live message streams into frames (the live nodes' counterpart of ``Recording``).

Subscriber callbacks, in whatever threads the ROS client library runs them, hand messages to
``MessageSync.put``; the processing thread calls ``MessageSync.next_frame``, which absorbs them
(TF, camera model, scans, goal, images) and returns the newest frame that is ready. A frame is
ready as ``Recording.frames`` hands one out: once images, scans or TF stamped ``lookahead_ns``
past it have arrived (so the nearest scan is in) and, with ``tf_target``, TF can place its camera
at its stamp (some TF is stamped ahead of time, so the clock alone does not say so); or, on a
robot whose other streams are sparse, after waiting ``max_wait_s``. When processing falls
behind, the newest usable frame is taken and older ones dropped (counted): live, the newest
picture matters.
When the stamps jump back by more than a second (a bag played in a loop, a simulator reset),
the buffers are cleared and ``time_jumps`` counts it, so that the caller can reset its tracks.

Messages are duck-typed (``bags.convert``): rospy, rclpy and rosbags messages all work.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any

from bags.convert import camera_info_to_model, pose_stamped_to_goal, scan_to_record, stamp_ns
from bags.errors import DecodeError
from bags.reader import Goal, SensorFrame, SyncConfig, decode_pair, feed_tf
from calib.camera import CameraModel
from calib.errors import CalibError
from calib.records import Scan
from calib.tf import TfBuffer

__all__ = ["ROLES", "MessageSync"]

#: Roles ``MessageSync.put`` accepts (those of ``bags.reader.TopicMap`` but odometry).
ROLES = ("rgb", "depth", "camera_info", "scan", "tf", "tf_static", "goal")

_DROPPED = "dropped: a newer frame was ready (processing behind the camera)"
_JUMP_NS = 1_000_000_000


@dataclass
class _Pending:
    stamp: int
    msg: Any
    arrived: float  # monotonic seconds


class MessageSync:
    """Thread-safe inbox of live messages; synchronised ``SensorFrame``s out.

    Args:
        sync: pairing tolerances and buffer sizes (as for recordings).
        camera: intrinsics to use instead of the camera_info topic's.
        tf_cache_ns: how much TF history to keep.
        max_wait_s: longest wait for the lookahead before a frame is handed out anyway.
        tf_target: the frame the camera must be placeable in (by TF, at the image's stamp)
            before a frame is ready; None when the camera pose comes from elsewhere.

    Attributes:
        tf: the TF buffer, fed from the ``tf`` and ``tf_static`` messages.
        skipped: reasons frames or messages were not used, counted.
    """

    def __init__(
        self,
        sync: SyncConfig = SyncConfig(),
        camera: CameraModel | None = None,
        *,
        tf_cache_ns: int = 10_000_000_000,
        max_wait_s: float = 0.5,
        tf_target: str | None = None,
    ) -> None:
        self.sync = sync
        self.tf = TfBuffer(cache_ns=tf_cache_ns)
        self.tf_target = tf_target
        self.time_jumps = 0
        self.skipped: Counter[str] = Counter()
        self.max_wait_s = max_wait_s
        self._camera_override = camera
        self._camera = camera
        self._cond = threading.Condition()
        self._inbox: list[tuple[str, Any, float]] = []
        self._rgb: deque[_Pending] = deque()
        self._depth: deque[tuple[int, Any]] = deque()
        self._scans: deque[Scan] = deque(maxlen=sync.max_pending)
        self._goal: Goal | None = None
        self._clock = -(2**62)  # newest stamp seen on any stream
        self._newest_depth = -(2**62)
        self._last = -1

    def put(self, role: str, msg: Any) -> None:
        """Hand over one message (from any thread)."""
        if role not in ROLES:
            msg_ = f"unknown role {role!r}; roles: {', '.join(ROLES)}"
            raise ValueError(msg_)
        with self._cond:
            self._inbox.append((role, msg, time.monotonic()))
            self._cond.notify()

    def next_frame(self, timeout: float) -> SensorFrame | None:
        """The newest ready frame, waiting up to ``timeout`` seconds; None when none is ready."""
        deadline = time.monotonic() + timeout
        while True:
            with self._cond:
                items, self._inbox = self._inbox, []
            for role, msg, arrived in items:
                self._absorb(role, msg, arrived)
            frame = self._ready(time.monotonic())
            if frame is not None:
                return frame
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            with self._cond:
                if not self._inbox:
                    # wake for new messages, and now and then for frames that waited long enough
                    self._cond.wait(min(remaining, 0.02))

    def _absorb(self, role: str, msg: Any, arrived: float) -> None:
        try:
            if role in ("tf", "tf_static"):
                feed_tf(self.tf, msg, role == "tf_static", self.skipped)
                if role == "tf" and msg.transforms:
                    self._clock = max(self._clock, max(stamp_ns(t.header) for t in msg.transforms))
            elif role == "camera_info":
                if self._camera_override is None:
                    self._camera = camera_info_to_model(msg)
            elif role == "scan":
                scan = scan_to_record(msg)
                self._scans.append(scan)
                self._clock = max(self._clock, scan.stamp_ns)
            elif role == "goal":
                self._goal = Goal(*pose_stamped_to_goal(msg))
            elif role == "rgb":
                s = stamp_ns(msg.header)
                if self._last >= 0 and s < self._last - _JUMP_NS:
                    self._restart()
                self._rgb.append(_Pending(s, msg, arrived))
                self._clock = max(self._clock, s)
                while len(self._rgb) > self.sync.max_pending:
                    self._rgb.popleft()
                    self.skipped[_DROPPED] += 1
            else:  # depth
                s = stamp_ns(msg.header)
                self._depth.append((s, msg))
                self._newest_depth = max(self._newest_depth, s)
                self._clock = max(self._clock, s)
                while len(self._depth) > self.sync.max_pending:
                    self._depth.popleft()
        except DecodeError as err:
            self.skipped[f"{role}: {err}"] += 1

    def _restart(self) -> None:
        """Time went back: forget everything stamped and dynamic TF; keep static TF (latched,
        sent once) and the camera model."""
        self.time_jumps += 1
        self.skipped["time jumped back: buffers cleared"] += 1
        if self._rgb:
            self.skipped["image still waiting when time jumped back"] += len(self._rgb)
        self.tf.clear_dynamic()
        self._rgb.clear()
        self._depth.clear()
        self._scans.clear()
        self._clock = self._newest_depth = -(2**62)
        self._last = -1

    def _placeable(self, p: _Pending) -> bool:
        if self.tf_target is None:
            return True
        try:
            self.tf.lookup(self.tf_target, str(p.msg.header.frame_id).lstrip("/"), p.stamp)
        except CalibError:  # TF lookup errors, and an empty or bad frame id
            return False
        return True

    def _is_ready(self, p: _Pending, now: float) -> bool:
        tol = self.sync.pair_tolerance_ns
        ahead = max(tol, self.sync.lookahead_ns)
        waiting = self._newest_depth < p.stamp + tol or self._clock < p.stamp + ahead
        return (not waiting and self._placeable(p)) or now - p.arrived >= self.max_wait_s

    def _ready(self, now: float) -> SensorFrame | None:
        ready = [p for p in self._rgb if self._is_ready(p, now)]
        frame = None
        for p in reversed(ready):  # the newest that can be used; older ones are dropped
            self._rgb.remove(p)
            if frame is not None:
                self.skipped[_DROPPED] += 1
                continue
            frame = self._pair(p)
        return frame

    def _pair(self, p: _Pending) -> SensorFrame | None:
        s, tol = p.stamp, self.sync.pair_tolerance_ns
        if s <= self._last:
            self.skipped["rgb stamp not after the previous frame"] += 1
            return None
        near = min(self._depth, key=lambda d: abs(d[0] - s), default=None)
        if near is None or abs(near[0] - s) > tol:
            self.skipped["no depth image within the pairing tolerance"] += 1
            return None
        if self._camera is None:
            self.skipped["no camera_info before the image"] += 1
            return None
        rgbd = decode_pair(s, p.msg, near[1], self._camera, self.skipped)
        if rgbd is None:
            return None
        self._last = s
        while self._depth and self._depth[0][0] < s - tol:
            self._depth.popleft()
        scan = min(self._scans, key=lambda sc: abs(sc.stamp_ns - s), default=None)
        if scan is not None and abs(scan.stamp_ns - s) > self.sync.scan_tolerance_ns:
            scan = None
        return SensorFrame(rgbd, scan, self._goal)
