"""Synchronising live message streams into frames (the live nodes' counterpart of ``Recording``).

Subscriber callbacks, in whatever threads the ROS client library runs them, hand messages to
``MessageSync.put``; the processing thread calls ``MessageSync.next_frame``, which absorbs them
and returns the newest frame that is ready. Pairing is ``bags.frames.FrameAssembler``'s, the
recording reader's: a frame is ready as soon as its depth, scan and TF are decided (TF places
its camera at its stamp, the nearest scan is in or cannot come within tolerance), or, on a robot
whose other streams are sparse, after waiting ``max_wait_s``. When processing falls behind, the
newest ready frame is taken and older ones dropped (counted): live, the newest picture matters.
When the stamps jump back by more than a second (a bag played in a loop, a simulator reset),
what is stamped after the new time (the old time line) is forgotten, while the depth images,
scans and TF of the new time line that came before its first colour image are kept, and
``time_jumps`` counts it, so that the caller can reset its tracks.

Messages are duck-typed (``bags.convert``): rospy, rclpy and rosbags messages all work.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from typing import Any

from bags.convert import stamp_ns
from bags.errors import DecodeError
from bags.frames import ROLES, FrameAssembler, Pending, SensorFrame, SyncConfig
from calib.camera import CameraModel
from calib.tf import TfBuffer

__all__ = ["ROLES", "MessageSync"]

_DROPPED = "dropped: a newer frame was ready (processing behind the camera)"
_JUMP_NS = 1_000_000_000


class MessageSync:
    """Thread-safe inbox of live messages; synchronised ``SensorFrame``s out.

    Args:
        sync: pairing tolerances and buffer sizes (as for recordings).
        camera: intrinsics to use instead of the camera_info topic's.
        tf_cache_ns: how much TF history to keep.
        max_wait_s: longest wait for depth, scan and TF before a frame is handed out anyway.
        tf_target: the frame the camera must be placeable in (by TF, at the image's stamp)
            before a frame is ready; None when the camera pose comes from elsewhere.
        robot_frame: the robot's base frame, placed as well when given.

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
        robot_frame: str | None = None,
    ) -> None:
        self.sync = sync
        self.tf = TfBuffer(cache_ns=tf_cache_ns)
        self.time_jumps = 0
        self.skipped: Counter[str] = Counter()
        self.max_wait_s = max_wait_s
        self.last_image: float | None = None  # monotonic arrival of the newest colour image
        self._asm = FrameAssembler(
            sync, self.tf, self.skipped, camera=camera, tf_target=tf_target, robot_frame=robot_frame
        )
        self._cond = threading.Condition()
        self._inbox: list[tuple[str, Any, float]] = []
        # TF stamped before what the TF buffer keeps: a new time line's, come before its first
        # colour image (DDS keeps the order within a topic, not across); fed in at the jump
        self._early_tf: deque[Any] = deque(maxlen=100)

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
        asm = self._asm
        if role == "tf" and self._tf_stamp(msg) < asm.clock - self.tf.cache_ns:
            self._early_tf.append(msg)
            return
        if role == "rgb":
            try:
                s = stamp_ns(msg.header)
            except DecodeError as err:
                self.skipped[f"rgb: {err}"] += 1
                return
            if asm.last >= 0 and s < asm.last - _JUMP_NS:
                self._restart(s)
            self.last_image = arrived
        asm.add(role, msg, arrived)
        while len(asm.rgb) > self.sync.max_pending:
            asm.rgb.popleft()
            self.skipped[_DROPPED] += 1

    def _restart(self, stamp: int) -> None:
        """Time went back to ``stamp``: forget what is stamped after it (the old time line),
        keep what of the new one came before this image, static TF and the camera model."""
        self.time_jumps += 1
        self.skipped["time jumped back: buffers cleared"] += 1
        if self._asm.rgb:
            self.skipped["image still waiting when time jumped back"] += len(self._asm.rgb)
        self._asm.restart(stamp, _JUMP_NS)
        while self._early_tf:
            self._asm.add("tf", self._early_tf.popleft())

    @staticmethod
    def _tf_stamp(msg: Any) -> int:
        """The newest stamp of a TFMessage (the assembler counts a malformed one)."""
        try:
            return max((stamp_ns(t.header) for t in msg.transforms), default=2**62)
        except (DecodeError, AttributeError):
            return 2**62

    def _ready(self, now: float) -> SensorFrame | None:
        asm = self._asm
        ready: list[Pending] = [
            p for p in asm.rgb if asm.decided(p) or now - p.arrived >= self.max_wait_s
        ]
        frame = None
        for p in reversed(ready):  # the newest that can be used; older ones are dropped
            asm.rgb.remove(p)
            if frame is not None:
                self.skipped[_DROPPED] += 1
                continue
            frame = asm.pair(p)
        return frame
