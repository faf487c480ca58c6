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

Options: ``socialnav.config`` (a params file, flags, and on ROS 2 ROS parameters). On ROS 2 the
node can be a managed (lifecycle) one, configured and activated by a lifecycle manager
(``run_live``'s ``lifecycle``; docs/architecture.md, "The live node").
"""

from __future__ import annotations

import functools
import signal
import threading
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np

from bags.frames import SensorFrame
from bags.reader import TopicMap
from costmap.grid import GRID, INPUT_CHANNELS
from socialnav.config import Config
from socialnav.live.protocol import LIFECYCLE, ROLE_TYPES, LiveError, Middleware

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


def _load(cfg: Config) -> tuple[Any, Any, Any]:
    """Calibration, detector and network of ``cfg``, warmed up."""
    from costmap.errors import ModelError
    from perception.errors import PerceptionError
    from socialnav.pipeline import ReplayError, calibration_file
    from socialnav.runtime import load_runtime

    try:
        calibration = calibration_file(cfg)
        rt = load_runtime(cfg, streams=1)  # lockstep: one frame in flight
    except (ReplayError, ModelError, PerceptionError, ValueError, OSError) as err:
        raise LiveError(str(err)) from err
    _warm_up(rt.detector, rt.model)
    return calibration, rt.detector, rt.model


class _Pipeline:
    """What the node runs frames with: calibration, detector, network, the processor, the
    publishers and the other sinks (a managed node makes it on configure); ``run`` subscribes
    and processes frames until halted (once for a plain node, once per activation for a
    managed one). Counts and timings add up over the runs."""

    def __init__(self, cfg: Config, mw: Middleware, name: str, loaded: Any = None) -> None:
        from socialnav.pipeline import FrameProcessor
        from socialnav.runtime import rerun_sink

        self.cfg, self.mw = cfg, mw
        self.calibration, detector, model = loaded or _load(cfg)
        self.proc = FrameProcessor(detector, model, cfg, self.calibration, name=name)
        self.proc.log = mw.warn
        self.publish = _Publish(mw, cfg)
        self.rerun = rerun_sink(cfg, name)
        self.schedule = _Schedule(detector, self.proc, mw)
        self.skipped: Counter[str] = Counter()
        self.wall = 0.0  # from each run's first frame to its end
        self.runs = 0

    def run(self, halt: threading.Event, max_frames: int | None = None) -> None:
        from bags.stream import MessageSync
        from socialnav.pipeline import run_frames

        cfg, mw, proc, calibration = self.cfg, self.mw, self.proc, self.calibration
        sync = MessageSync(
            cfg.sync,
            calibration.camera if calibration is not None else None,
            tf_cache_ns=10**10,
            max_wait_s=cfg.max_wait_ms / 1000,
            tf_target=None if calibration is not None else cfg.world_frame,
            robot_frame=None if calibration is not None else cfg.robot_frame,
        )
        background = [*([self.rerun] if self.rerun else []), _Status(mw, sync, proc)]
        background.append(self.schedule)
        # subscribe last, once everything is ready: a frame that waited for a slow start
        # would be dropped for the next one
        topics = cfg.topic_map(mw.ros1)
        for role in ROLE_TYPES:
            topic = getattr(topics, role)
            if not topic or (role == "goal" and cfg.goal is not None):
                continue
            mw.subscribe(role, topic, functools.partial(sync.put, role))
        mw.info(
            f"socialnav: {topics.rgb} + {topics.depth} → {cfg.costmap_topic} (world frame "
            f"{proc.world}" + ("" if calibration is not None else ", camera placed by TF") + ")"
        )
        source = _LiveSource(sync, mw, topics, halt)
        if self.runs:  # activated again: the tracks do not carry over the pause
            proc.restart_tracking()
        self.runs += 1
        try:
            run_frames(
                source,
                proc,
                [self.publish],  # on the critical path
                background=background,  # rerun, the status line, the schedule
                max_frames=max_frames,
                source_stage="wait",
                halt=halt,
                lockstep=True,  # TF decided as a replay decides it (cell for cell)
            )
        finally:
            self.skipped += sync.skipped
            if source.first is not None:
                self.wall += time.perf_counter() - source.first

    def summary(self) -> dict[str, Any]:
        summary = self.proc.summary(self.skipped, self.wall)
        summary["detector"].update(self.schedule.summary())
        return summary

    def close(self) -> None:
        if self.rerun is not None:
            self.rerun.close()
            self.rerun = None


class _Managed:
    """The transitions of the managed (lifecycle) ROS 2 node (``socialnav.live.ros2.
    Transitions``), called in the executor's thread; the frames are run in the main thread
    (``serve``). configure reads and checks the parameters and loads the detector and the
    network; activate subscribes and publishes; deactivate stops both; cleanup releases what
    configure made; shutdown ends ``serve``."""

    def __init__(self, cfg: Config, name: str, stop: threading.Event) -> None:
        self.cfg, self.name, self.stop = cfg, name, stop
        self.mw: Any = None
        self.pipeline: _Pipeline | None = None
        self.last: _Pipeline | None = None  # the summary's
        self.halt = threading.Event()  # the active run's
        self.halt.set()
        self.wake = threading.Event()  # a run is wanted
        self.idle = threading.Event()  # no run in progress
        self.idle.set()

    def configure(self) -> None:
        self.pipeline = self.last = _Pipeline(self.mw.parameters(self.cfg), self.mw, self.name)
        self.mw.info("socialnav: configured (inactive: activate to subscribe and publish)")

    def activate(self) -> None:
        self.halt.clear()
        self.idle.clear()
        self.wake.set()

    def deactivate(self) -> None:
        self.halt.set()
        self.wake.clear()
        self.idle.wait()
        self.mw.unsubscribe()
        self.mw.info("socialnav: deactivated: unsubscribed, publishing nothing")

    def cleanup(self) -> None:
        if self.pipeline is not None:
            self.pipeline.close()
            self.pipeline = None
        self.mw.unpublish()

    def shutdown(self) -> None:
        self.deactivate()
        self.cleanup()
        self.stop.set()

    def serve(self, max_frames: int | None) -> None:
        """Runs frames while active, until ``stop`` (a signal, shutdown, ``max_frames``)."""
        while not self.stop.is_set() and self.mw.ok():
            if not self.wake.wait(0.1):
                continue
            self.wake.clear()
            try:
                assert self.pipeline is not None  # activate comes after configure
                self.pipeline.run(self.halt, max_frames)
                if max_frames is not None and self.pipeline.proc.counts["processed"] >= max_frames:
                    self.stop.set()
            finally:
                self.idle.set()
        self.halt.set()
        time.sleep(0.3)  # the shutdown transition's reply and the last maps go out


def _ros1_or_2(ros1: bool, name: str, ros_args: list[str], managed: _Managed | None) -> Any:
    if ros1:
        from socialnav.live.ros1 import Ros1

        return Ros1(name, ros_args)
    from socialnav.live.ros2 import Ros2

    return Ros2(name, ros_args, lifecycle=managed)


def run_live(
    cfg: Config,
    *,
    ros1: bool,
    node_name: str = "socialnav",
    max_frames: int | None = None,
    ros_args: list[str] | None = None,
    lifecycle: str = "off",
) -> dict[str, Any] | None:
    """Run the node until ROS shuts down, SIGINT/SIGTERM, ``max_frames`` frames, or (managed)
    the shutdown transition.

    ``lifecycle`` (ROS 2): ``off``, a plain node that subscribes and publishes at once;
    ``managed``, a lifecycle node that waits for its transitions (``nav2_lifecycle_manager``,
    ``ros2 lifecycle set``); ``autostart``, the same node configuring and activating itself,
    as a lifecycle manager with ``autostart`` does.

    Returns:
        The summary of the run (as ``replay``'s, without outputs): frames, skips, timings; None
        for a managed node that was never configured.

    Raises:
        LiveError: the client library or message packages are missing, a parameter is bad,
            the detector, model or calibration cannot be loaded, or the ROS 1 master is gone.
    """
    from socialnav.config import ConfigError

    if cfg.rerun is not None and not (cfg.rerun.endswith(".rrd") or cfg.rerun_viewer):
        msg = f"rerun: a .rrd file name or a viewer address (rerun+http://…), not {cfg.rerun!r}"
        raise LiveError(msg)
    if lifecycle not in LIFECYCLE:
        msg = f"lifecycle: one of {', '.join(LIFECYCLE)}, not {lifecycle!r}"
        raise LiveError(msg)
    if ros1 and lifecycle != "off":
        msg = "a lifecycle (managed) node is ROS 2's: leave --lifecycle out with --ros1"
        raise LiveError(msg)
    stop = threading.Event()

    managed = _Managed(cfg, node_name, stop) if lifecycle != "off" else None

    def on_signal(signum: int, _: Any) -> None:
        stop.set()
        if managed is not None:
            managed.halt.set()

    # ROS 1: everything loaded before the node registers (rospy waits for a master); ROS 2:
    # the node first, its parameters may name the model
    loaded = _load(cfg) if ros1 else None
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    pipeline = None
    try:
        mw = _ros1_or_2(ros1, node_name, list(ros_args or []), managed)
        try:
            if managed is not None:
                managed.mw = mw
                if lifecycle == "autostart":
                    _autostart(mw)
                else:
                    mw.info("socialnav: a managed node, unconfigured: waiting for configure")
                managed.serve(max_frames)
                pipeline = managed.last
                if managed.pipeline is not None:
                    managed.pipeline.close()
            else:
                pipeline = _Pipeline(mw.parameters(cfg) if not ros1 else cfg, mw, node_name, loaded)
                try:
                    pipeline.run(stop, max_frames)
                    time.sleep(0.3)  # let the publishers send the last maps
                finally:
                    pipeline.close()
        except ConfigError as err:
            raise LiveError(str(err)) from err
        finally:
            mw.close()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return None if pipeline is None else pipeline.summary()  # None: never configured


def _autostart(mw: Any) -> None:
    """configure and activate, as a lifecycle manager's autostart does.

    Raises:
        LiveError: a transition failed (the node logged why).
    """
    from rclpy.lifecycle import TransitionCallbackReturn

    for name in ("configure", "activate"):
        if getattr(mw.node, f"trigger_{name}")() != TransitionCallbackReturn.SUCCESS:
            msg = f"lifecycle: {name} failed (see the log above)"
            raise LiveError(msg)
