"""``socialnav live``: the pipeline as a ROS node on the robot, ROS 1 or ROS 2.

Subscribes to the head camera (colour, depth, camera_info), the laser scan, TF and the goal;
publishes, for every processed frame, the social cost map (nav_msgs/OccupancyGrid, int8 0..100,
in the world frame, stamped with the image's stamp) and the people it was made from
(geometry_msgs/PoseArray). The core here is shared: the ROS client library is an adapter
(``socialnav.live.ros1``: rospy; ``socialnav.live.ros2``: rclpy) that subscribes, publishes and
logs through ``socialnav.live.protocol.Middleware``.
Subscriber callbacks only hand messages to a ``MessageSync``; the main thread takes the newest
ready frame (as soon as TF places its camera and its scan is decided), runs it through the
replay's ``FrameProcessor`` in ``pipeline.run_frames``, and publishes. Frames it cannot keep up
with are dropped (counted).

Options: ``socialnav.config`` (a params file, flags, and on ROS 2 ROS parameters).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from bags.frames import SensorFrame
from bags.reader import TopicMap
from costmap.grid import GRID, INPUT_CHANNELS
from socialnav.config import Config
from socialnav.live.protocol import ROLE_TYPES, LiveError, Middleware

__all__ = ["run_live"]

#: After this long without a frame the node says what it waits for (again every as long).
QUIET_S = 5.0
#: A status line this often.
STATUS_S = 10.0


def _warm_up(detector: Any, model: Any, shape: tuple[int, int] = (480, 640)) -> None:
    """Compile the detector(s) for a VGA image and trace the network before the first frame,
    which would otherwise wait a second or more (an alternating detector's count stays put)."""
    blank = np.zeros((*shape, 3), dtype=np.uint8)
    for d in (detector.full, detector.fast) if hasattr(detector, "full") else (detector,):
        d.detect(blank)
    model.predict_grids(np.zeros((1, INPUT_CHANNELS, GRID.size, GRID.size), dtype=np.float32))


class _LiveSource:
    """``MessageSync`` as a ``pipeline.FrameSource``: frames until the node stops; says once
    why frames are skipped, and when the camera has been silent for ``QUIET_S``."""

    def __init__(self, sync: Any, mw: Middleware, topics: TopicMap, stop: threading.Event):
        self.sync, self.mw, self.topics, self.stop = sync, mw, topics, stop
        self.tf, self.skipped = sync.tf, sync.skipped
        self.first: float | None = None  # perf_counter of the first frame

    @property
    def time_jumps(self) -> int:
        return self.sync.time_jumps

    def frames(self) -> Iterator[SensorFrame]:
        told: set[str] = set()
        quiet_since = time.monotonic()
        silent = False
        while self.mw.ok() and not self.stop.is_set():
            self.mw.check()
            frame = self.sync.next_frame(0.1)
            for reason in self.sync.skipped.keys() - told:
                told.add(reason)
                self.mw.warn(f"socialnav: {reason}")
            if frame is None:
                if time.monotonic() - quiet_since > QUIET_S:
                    quiet_since = time.monotonic()
                    silent = True
                    t = self.topics
                    self.mw.warn(
                        f"socialnav: no frame for {QUIET_S:g} s: waiting for {t.rgb}, {t.depth} "
                        f"and {t.camera_info}" + self._tf_wait()
                    )
                continue
            if silent:
                silent = False
                self.mw.info("socialnav: frames again; publishing resumes")
            quiet_since = time.monotonic()
            self.first = self.first or time.perf_counter()
            yield frame

    def _tf_wait(self) -> str:
        """What TF lacks, when images come but cannot be placed."""
        asm = self.sync._asm
        if asm.tf_target is None or not asm.rgb:
            return ""
        cam = str(asm.rgb[-1].msg.header.frame_id).lstrip("/")
        return f" (images arrive; TF cannot place {cam} in {asm.tf_target} at their stamps)"


class _Status:
    """Every ``STATUS_S`` seconds, one log line: frame rate, people, dropped and skipped frames."""

    def __init__(self, mw: Middleware, sync: Any, proc: Any) -> None:
        self.mw, self.sync, self.proc = mw, sync, proc
        self.t0 = time.monotonic()
        self.n0 = self.skipped0 = 0

    def __call__(self, r: Any) -> None:
        now = time.monotonic()
        if now - self.t0 < STATUS_S:
            return
        n = self.proc.counts["processed"]
        skipped = sum(self.sync.skipped.values()) + sum(self.proc.warn.counts.values())
        self.mw.info(
            f"socialnav: {(n - self.n0) / (now - self.t0):.1f} frames/s, {len(r.people)} people "
            f"in the cost map, {skipped - self.skipped0} frames skipped or dropped in the last "
            f"{now - self.t0:.0f} s"
        )
        self.t0, self.n0, self.skipped0 = now, n, skipped


class _Publish:
    """The cost map and its people to the node's publishers (one message factory for rospy
    and rclpy, the one that writes the output bags)."""

    def __init__(self, mw: Middleware, cfg: Config) -> None:
        self.f = mw.factory
        self.grid = mw.publisher(cfg.costmap_topic, "nav_msgs/msg/OccupancyGrid")
        self.people = mw.publisher(cfg.people_topic, "geometry_msgs/msg/PoseArray")

    def __call__(self, r: Any) -> None:
        c = r.costmap
        if c is None:
            return
        values = c.to_occupancy_values()
        self.grid(
            self.f.occupancy_grid(
                c.stamp_ns, c.frame_id, c.origin_xy, c.resolution, values, c.cost.shape[0]
            )
        )
        self.people(self.f.pose_array(c.stamp_ns, c.frame_id, r.people))


class _Schedule:
    """The detector's full-size frames as often as the CPU affords, live: every ``WINDOW_S``
    the detector's time per frame is set against the camera's period, and the full size comes
    half as often when the detector took over ``BUSY`` of the period (it works beside the rest
    of the pipeline, so it is what falls behind), twice as often again (down to the configured
    ``full_every``) below ``IDLE``. Replay keeps its fixed schedule: its outputs must not depend
    on timing."""

    WINDOW_S = 2.0
    BUSY, IDLE = 0.8, 0.4
    LONGEST = 16

    def __init__(self, detector: Any, proc: Any, mw: Middleware) -> None:
        self.detector, self.proc, self.mw = detector, proc, mw
        self.base = getattr(detector, "every", 1)
        self.seen = [self.base, self.base]  # the shortest and longest used
        self.changes = 0
        self._t0: float | None = None
        self._mark = (0.0, 0, 0)  # detect seconds, frames processed, first stamp

    def __call__(self, r: Any) -> None:
        if not hasattr(self.detector, "every"):  # one image size only
            return
        now = time.monotonic()
        detect, n = self.proc.stages.seconds["detect"], self.proc.counts["processed"]
        stamp = r.frame.rgbd.stamp_ns
        if self._t0 is None or n <= self._mark[1]:
            self._t0, self._mark = now, (detect, n, stamp)
            return
        if now - self._t0 < self.WINDOW_S:
            return
        d0, n0, s0 = self._mark
        period = (stamp - s0) / 1e9 / (n - n0)  # between processed frames: drops included
        busy = (detect - d0) / (n - n0) / max(period, 1e-3)
        every = self.detector.every
        if busy > self.BUSY and every < self.LONGEST:
            every *= 2
        elif busy < self.IDLE and every > self.base:
            every //= 2
        if every != self.detector.every:
            self.changes += 1
            self.mw.info(
                f"socialnav: the detector took {100 * busy:.0f} % of the camera's period: the "
                f"full image size now every {every} frames"
            )
            self.detector.every = every
            self.seen = [min(self.seen[0], every), max(self.seen[1], every)]
        self._t0, self._mark = now, (detect, n, stamp)

    def summary(self) -> dict[str, Any]:
        return {
            "full_every": {"configured": self.base, "range": self.seen, "changes": self.changes}
        }


def _middleware(ros1: bool, cfg: Config, ros_args: list[str], name: str) -> tuple[Any, Config]:
    if ros1:
        from socialnav.live.ros1 import Ros1

        return Ros1(name, ros_args), cfg
    from socialnav.live.ros2 import Ros2

    mw = Ros2(name, ros_args)
    try:
        return mw, mw.parameters(cfg)
    except BaseException:
        mw.close()
        raise


def run_live(
    cfg: Config,
    *,
    ros1: bool,
    node_name: str = "socialnav",
    max_frames: int | None = None,
    ros_args: list[str] | None = None,
) -> dict[str, Any]:
    """Run the node until ROS shuts down, SIGINT/SIGTERM, or ``max_frames`` frames.

    Returns:
        The summary of the run (as ``replay``'s, without outputs): frames, skips, timings.

    Raises:
        LiveError: the client library or message packages are missing, a parameter is bad,
            the detector, model or calibration cannot be loaded, or the ROS 1 master is gone.
    """
    from bags.stream import MessageSync
    from costmap.errors import ModelError
    from perception.errors import PerceptionError
    from socialnav.config import ConfigError
    from socialnav.pipeline import FrameProcessor, ReplayError, calibration_file, run_frames
    from socialnav.runtime import load_runtime, rerun_sink

    if cfg.rerun is not None and not (cfg.rerun.endswith(".rrd") or cfg.rerun_viewer):
        msg = f"rerun: a .rrd file name or a viewer address (rerun+http://…), not {cfg.rerun!r}"
        raise LiveError(msg)
    stop = threading.Event()

    def on_signal(signum: int, _: Any) -> None:
        stop.set()

    def load(cfg: Config) -> tuple[Any, Any, Any]:
        try:
            calibration = calibration_file(cfg)
            rt = load_runtime(cfg, streams=1)  # lockstep: one frame in flight
        except (ReplayError, ModelError, PerceptionError, ValueError, OSError) as err:
            raise LiveError(str(err)) from err
        _warm_up(rt.detector, rt.model)
        return calibration, rt.detector, rt.model

    # ROS 1: everything loaded before the node registers (rospy waits for a master); ROS 2:
    # the node first, its parameters may name the model
    loaded = load(cfg) if ros1 else None
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        mw, cfg = _middleware(ros1, cfg, list(ros_args or []), node_name)
    except ConfigError as err:
        raise LiveError(str(err)) from err
    sinks: list[Any] = []
    rerun = None
    try:
        calibration, detector, model = loaded or load(cfg)
        proc = FrameProcessor(detector, model, cfg, calibration, name=node_name)
        proc.log = mw.warn
        sync = MessageSync(
            cfg.sync,
            calibration.camera if calibration is not None else None,
            tf_cache_ns=10**10,
            max_wait_s=cfg.max_wait_ms / 1000,
            tf_target=None if calibration is not None else cfg.world_frame,
            robot_frame=None if calibration is not None else cfg.robot_frame,
        )
        sinks.append(_Publish(mw, cfg))
        rerun = rerun_sink(cfg, node_name)
        if rerun is not None:
            sinks.append(rerun)
        sinks.append(_Status(mw, sync, proc))
        schedule = _Schedule(detector, proc, mw)
        sinks.append(schedule)
        # subscribe last, once everything is ready: a frame that waited for a slow start
        # would be dropped for the next one
        topics = cfg.topic_map(ros1)
        for role in ROLE_TYPES:
            topic = getattr(topics, role)
            if not topic or (role == "goal" and cfg.goal is not None):
                continue
            mw.subscribe(role, topic, lambda msg, role=role: sync.put(role, msg))
        mw.info(
            f"socialnav: {topics.rgb} + {topics.depth} → {cfg.costmap_topic} (world frame "
            f"{proc.world}" + ("" if calibration is not None else ", camera placed by TF") + ")"
        )
        source = _LiveSource(sync, mw, topics, stop)
        run_frames(
            source,
            proc,
            sinks[:1],  # the publishers, on the critical path
            background=sinks[1:],  # rerun, the status line
            max_frames=max_frames,
            source_stage="wait",
            halt=stop,
            lockstep=True,  # TF decided as a replay decides it (cell for cell)
        )
        time.sleep(0.3)  # let the publishers send the last maps
    finally:
        if rerun is not None:
            rerun.close()
        mw.close()
        for s, h in old.items():
            signal.signal(s, h)
    # the frame rate counts from the first frame, not from the wait for the camera
    wall = 0.0 if source.first is None else time.perf_counter() - source.first
    summary = proc.summary(sync.skipped, wall)
    summary["detector"].update(schedule.summary())
    return summary
