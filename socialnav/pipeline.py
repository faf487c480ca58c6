"""The one run loop: a source of frames → ``FrameProcessor`` (perception → tracking → social
cost map) → sinks. Replay and the live nodes differ only in their source (a ``Recording``, or a
``MessageSync`` fed by rospy or rclpy) and their sinks (output bag and tracks.jsonl, or ROS
publishers; rerun for both): ``run_frames`` drives them all.

The loop's threads and the order it guarantees: docs/architecture.md, "One run loop". One
recording's replay into files is ``socialnav.replay.recording``.

Frames that cannot be used (no camera pose, time going backwards, undecodable images …) are
skipped and counted with their reason; a warning is printed once per reason.
"""

from __future__ import annotations

import json
import math
import queue
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bags.frames import SensorFrame
from bags.writer import OutputBag
from calib.calibfile import Calibration, read_calibration
from calib.errors import CalibError, TfLookupError
from calib.records import Scan
from calib.tf import TfBuffer
from calib.transform import Transform
from costmap.grid import GRID, SocialCostmap, rasterize
from costmap.model import CostModel
from perception.detector import Detections, Detector
from perception.laser import fuse, laser_people
from perception.localize import localize
from socialnav.config import Config
from socialnav.errors import SocialnavError
from tracking.tracker import CONFIRMED, MEMORY, Track, Tracker, TrackingError

__all__ = [
    "BagSink",
    "FrameProcessor",
    "FrameResult",
    "FrameSource",
    "Prepared",
    "ReplayError",
    "Sink",
    "Stages",
    "TracksSink",
    "calibration_file",
    "run_frames",
]

STAGES = ("decode", "pose", "detect", "localise", "track", "grid", "network", "write")
_HALF_WINDOW = GRID.size * GRID.resolution / 2  # the grid reaches this far from the robot [m]


class ReplayError(SocialnavError):
    """A recording cannot be replayed at all (printed as one line by the CLI)."""


class Stages:
    """Seconds spent per pipeline stage."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(STAGES, 0.0)

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


@dataclass(frozen=True)
class FrameResult:
    """Everything the pipeline knows after one frame (handed to sinks such as rerun).

    ``people`` (n, 2) are the confirmed and remembered tracks the cost map was made from, in
    the world frame; ``costmap`` is None on frames where the network did not run; ``goal_xy``
    is the goal the network was given (None without one, or when it lies outside the grid);
    ``robot_yaw`` is the robot frame's heading in the world frame [rad] (0 with a calibration
    file, whose world is the robot's frame).
    """

    frame: SensorFrame
    world_from_camera: Transform
    robot_xy: np.ndarray
    robot_yaw: float
    detections: Detections
    observations: list
    tracks: list[Track]
    people: np.ndarray
    costmap: SocialCostmap | None
    goal_xy: np.ndarray | None
    scan_pose: Transform | None


@dataclass(frozen=True)
class Prepared:
    """A frame placed by TF, ready for detection: the camera and robot poses at its stamp, the
    scanner's pose at the scan's, and the goal in the world frame (None without one)."""

    frame: SensorFrame
    world_from_camera: Transform
    robot_xy: np.ndarray
    robot_yaw: float
    scan_pose: Transform | None
    goal: np.ndarray | None
    index: int = 0  # frames prepared before this one


class _Warnings:
    """Skip reasons, counted; each told once."""

    def __init__(self, name: str, quiet: bool, log: Callable[[str], None]) -> None:
        self.name, self.quiet, self.log = name, quiet, log
        self.counts: Counter[str] = Counter()

    def __call__(self, reason: str) -> None:
        if reason not in self.counts and not self.quiet:
            self.log(f"warning: {self.name}: {reason} (skipping such frames)")
        self.counts[reason] += 1


def calibration_file(cfg: Config) -> Calibration | None:
    """``--calib FILE`` (read before the recording, since it may carry the intrinsics); None for
    TF or ``auto``.

    Raises:
        ReplayError: the file cannot be read.
    """
    if cfg.calib is None or cfg.calib == "auto":
        return None
    try:
        return read_calibration(cfg.calib)
    except (OSError, CalibError) as err:
        raise ReplayError(str(err)) from err


def _track_line(stamp_ns: int, frame_id: str, tracks: list[Track]) -> str:
    return json.dumps(
        {
            "stamp_ns": int(stamp_ns),
            "frame_id": frame_id,
            "tracks": [
                {
                    "id": t.id,
                    "x": round(float(t.xy[0]), 4),
                    "y": round(float(t.xy[1]), 4),
                    "vx": round(float(t.vxy[0]), 4),
                    "vy": round(float(t.vxy[1]), 4),
                    "state": t.state,
                }
                for t in tracks
            ],
        }
    )


class FrameProcessor:
    """The pipeline for one frame at a time: camera pose → detection → localisation → tracking
    → social cost map. Shared by the replay and the live nodes; counts and stage times
    accumulate on it.

    Args:
        detector: person detector.
        model: social cost model.
        cfg: parameters (topics and sync are the caller's business).
        calibration: fixed camera pose (the world frame is then the robot frame), or None to
            take every pose from TF.
        name: what warnings are about (a recording's name, ``live``).
        quiet: no warnings or notes on stderr (they are still counted).
    """

    def __init__(
        self,
        detector: Detector,
        model: CostModel,
        cfg: Config = Config(),
        calibration: Calibration | None = None,
        *,
        name: str = "live",
        quiet: bool = False,
    ) -> None:
        self.detector, self.model, self.cfg, self.calibration = detector, model, cfg, calibration
        self.name, self.quiet = name, quiet
        self.log: Callable[[str], None] = lambda text: print(text, file=sys.stderr)
        self.world = cfg.robot_frame if calibration is not None else cfg.world_frame
        self.warn = _Warnings(name, quiet, lambda text: self.log(text))
        self.stages = Stages()
        self.tracker = Tracker(cfg.tracker)
        self.counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.ids: set[int] = set()
        self.had_goal = False
        self._told_no_goal = self._told_far_goal = False
        self._prepared = 0

    def note(self, text: str) -> None:
        """Tell the user something once (stderr, or the node's logger when set)."""
        if not self.quiet:
            self.log(f"note: {self.name}: {text}")

    def restart_tracking(self) -> None:
        """Forget every track (time jumped back: a looped bag, a simulator reset); ids go on
        from where they were, so the run's counts stay right."""
        self.tracker.reset()
        self.counts["tracking restarts"] += 1

    def process(self, frame: SensorFrame, tf: TfBuffer) -> FrameResult | None:
        """Run one frame; None when it is skipped (the reason is counted in ``warn``).

        The same as ``finish(prepare(frame, tf), detect(...))``: ``run_frames`` runs the three
        steps of consecutive frames at once, in threads of their own.
        """
        prepared = self.prepare(frame, tf)
        if prepared is None:
            return None
        return self.finish(prepared, self.detect(prepared))

    def prepare(self, frame: SensorFrame, tf: TfBuffer) -> Prepared | None:
        """What a frame needs of the source's TF buffer: the camera pose and the goal, looked
        up before the source reads the next frame (so a run reads TF as a sequential one does);
        None when the frame is skipped (the reason is counted in ``warn``)."""
        self.counts["read"] += 1
        with self.stages("pose"):
            pose = _camera_pose(tf, frame, self.calibration, self.cfg, self.world, self.warn)
            if pose is None:
                return None
            self._prepared += 1
            goal = _goal(tf, frame, self.cfg, self.world)
            return Prepared(frame, *pose, goal, self._prepared - 1)

    def detect(self, prepared: Prepared) -> Detections:
        """The people in a prepared frame's image. Threads may detect several frames at once
        when the detector is ``concurrent``: the schedule of image sizes follows the frames'
        indices, not the order of the calls."""
        with self.stages("detect"):
            at = getattr(self.detector, "detect_at", None)
            rgbd = prepared.frame.rgbd
            if at is not None:
                view = (rgbd.camera, prepared.world_from_camera)
                return at(rgbd.rgb, prepared.index, view)
            return self.detector.detect(rgbd.rgb)

    def finish(self, prepared: Prepared, det: Detections) -> FrameResult | None:
        """Localise, track and map a prepared frame with its detections, frames in order; None
        when it is skipped (the reason is counted in ``warn``)."""
        cfg, stages = self.cfg, self.stages
        frame, world_from_camera = prepared.frame, prepared.world_from_camera
        robot_xy, scan_pose, goal = prepared.robot_xy, prepared.scan_pose, prepared.goal
        stamp = frame.rgbd.stamp_ns
        with stages("localise"):
            obs, why = localize(
                stamp,
                frame.rgbd.depth,
                frame.rgbd.camera,
                world_from_camera,
                det.boxes,
                det.scores,
                cfg.localize,
            )
        self.rejected.update(why)
        if cfg.laser_people and frame.scan is not None and scan_pose is not None:
            with stages("localise"):  # the people beside the robot, out of the camera's view
                obs = fuse(obs, laser_people(frame.scan, scan_pose, cfg.laser))
        with stages("track"):
            try:
                tracks = self.tracker.update(
                    stamp,
                    obs,
                    frame.scan if scan_pose is not None else None,
                    scan_pose,
                    None
                    if math.isinf(det.reach) and det.near == 0
                    else (world_from_camera.translation[:2], det.reach, det.near),
                )
            except TrackingError as err:
                self.warn(str(err).split(":")[0])
                return None
        self.counts["processed"] += 1
        self.counts["detections"] += len(det)
        self.counts["observations"] += len(obs)
        self.ids.update(t.id for t in tracks if t.state != "tentative")
        self.had_goal = self.had_goal or goal is not None
        if goal is None and not self._told_no_goal and not self.quiet:
            self._told_no_goal = True
            self.note(
                "no goal yet (no --goal, none on the goal topic): no queue can be recognised "
                "until there is one"
            )
        if goal is not None and np.abs(goal - robot_xy).max() >= _HALF_WINDOW:
            # outside the grid the network cannot see it: maps as without a goal (groups are
            # still found, no queue is recognised) until the robot comes within reach
            self.counts["goal outside the grid"] += 1
            if not self._told_far_goal:
                self._told_far_goal = True
                self.note(
                    f"the goal ({goal[0]:.1f}, {goal[1]:.1f}) is "
                    f"{np.linalg.norm(goal - robot_xy):.1f} m from the robot, outside the "
                    f"{2 * _HALF_WINDOW:g} m grid: cost maps ignore it (no queue recognised) "
                    "while it is"
                )
            goal = None
        people = np.array([t.xy for t in tracks if t.state in (CONFIRMED, MEMORY)]).reshape(-1, 2)
        costmap = None
        if (self.counts["processed"] - 1) % cfg.every == 0:
            with stages("grid"):
                grid = rasterize(people - robot_xy, None if goal is None else goal - robot_xy)
            with stages("network"):
                cost = self.model.predict_grids(grid[None])[0]
            costmap = SocialCostmap(
                stamp, self.world, robot_xy - GRID.size * GRID.resolution / 2, GRID.resolution, cost
            )
            self.counts["costmaps"] += 1
        return FrameResult(
            frame,
            world_from_camera,
            robot_xy,
            prepared.robot_yaw,
            det,
            obs,
            tracks,
            people,
            costmap,
            goal,
            scan_pose,
        )

    def summary(self, skipped: Counter[str], wall: float) -> dict[str, Any]:
        """Counts, skip reasons (``skipped`` and this processor's), goal source and timings."""
        skipped = skipped + self.warn.counts
        counts = self.counts
        return {
            "world_frame": self.world,
            "camera_pose": "calibration" if self.calibration is not None else "tf",
            "frames": {
                "read": counts["read"],
                "processed": counts["processed"],
                "costmaps": counts["costmaps"],
                "skipped": sum(skipped.values()),
            },
            "skipped": dict(skipped),
            "detections": counts["detections"],
            "observations": counts["observations"],
            "boxes_rejected": dict(self.rejected),
            "tracks": len(self.ids),
            "tracking_restarts": counts["tracking restarts"],
            "frames_goal_outside_grid": counts["goal outside the grid"],
            "memories_cleared_by_lidar": len(self.tracker.cleared),
            "goal": "given"
            if self.cfg.goal
            else ("from the recording" if self.had_goal else "none (no queue can be recognised)"),
            "detector": _detector_summary(self.detector),
            "seconds": {k: round(self.stages.seconds[k], 4) for k in STAGES},
            "wall_seconds": round(wall, 3),
            "fps": round(counts["processed"] / wall, 2) if wall > 0 else 0.0,
        }


def _detector_summary(detector: Any) -> dict[str, Any]:
    """The detector's kind, precision and schedule of image sizes, for the summary."""
    out: dict[str, Any] = {
        "kind": type(detector).__name__,
        "precision": getattr(detector, "precision", "fp32"),
    }
    if hasattr(detector, "every"):  # AlternatingDetector
        out |= {
            "imgsz": getattr(detector.full, "imgsz", None),
            "fast_imgsz": getattr(detector.fast, "imgsz", None),
            "full_every": detector.every,
            "full_band": detector.band,
        }
    elif hasattr(detector, "imgsz"):
        out["imgsz"] = detector.imgsz
    return out


class FrameSource(Protocol):
    """Synchronised frames with the TF buffer that places them (a ``Recording``, or a live
    ``MessageSync`` behind a generator); ``time_jumps`` counts restarts of its clock."""

    @property
    def tf(self) -> TfBuffer: ...

    @property
    def skipped(self) -> Counter[str]: ...

    @property
    def time_jumps(self) -> int: ...

    def frames(self) -> Iterable[SensorFrame]: ...


Sink = Callable[[FrameResult], None]

#: Frames a replay submits for detection ahead of the one it finishes, per detector stream.
AHEAD = 4


def run_frames(
    source: FrameSource,
    proc: FrameProcessor,
    sinks: Sequence[Sink],
    *,
    background: Sequence[Sink] = (),
    max_frames: int | None = None,
    source_stage: str = "decode",
    halt: threading.Event | None = None,
    lockstep: bool = False,
) -> None:
    """The run loop of replay and the live nodes: each frame of ``source`` through ``proc``,
    each result to every sink (timed as ``write``), until the source ends, ``max_frames``
    frames were processed or ``halt`` is set (it is set on return, so a live source that
    watches it stops too). When the source's clock jumps back, the tracks restart.

    Threads work at once, each on its own frame: the source (decoding) and ``proc.prepare``;
    ``proc.detect``, in as many threads as the detector has streams when it is ``concurrent``
    (OpenVINO computes without Python's lock: on two cores, two frames' detections run at
    once, one thread each); ``proc.finish`` and ``sinks`` (this thread), frames in order;
    ``background``, the sinks that may lag (files, rerun: behind a bounded queue, so nothing
    is dropped and memory stays bounded), frames in order. TF is read before the next frame
    is, the detector's schedule follows the frames' indices and tracking takes them in order,
    so the outputs are those of ``proc.process`` frame after frame.

    ``source_stage`` names the stage the source's time counts as (``decode`` for recordings;
    live sources wait for the camera, which is no stage). ``lockstep``: the source is asked for
    a frame only once the one before is finished (live: a ``MessageSync`` takes in TF when it
    is asked for a frame, and hands a frame on as soon as TF places it within its tolerance;
    asked early, it decided frames on less TF than a replay of the same messages does).
    """
    halt = halt or threading.Event()
    turn = threading.Semaphore(1)

    def prepared() -> Iterator[tuple[Prepared, int]]:
        frames = iter(source.frames())
        while True:
            if lockstep:
                while not turn.acquire(timeout=0.05):
                    if halt.is_set():
                        return
            with proc.stages(source_stage):
                frame = next(frames, None)
            if frame is None:
                return
            jumps = source.time_jumps
            p = proc.prepare(frame, source.tf)
            if p is not None:
                yield p, jumps
            elif lockstep:
                turn.release()  # skipped: nothing to finish

    workers = getattr(proc.detector, "streams", 1) if getattr(proc.detector, "concurrent", 0) else 1
    pool = ThreadPoolExecutor(workers, thread_name_prefix="socialnav-detect")

    def submitted() -> Iterator[tuple[Prepared, int, Future[Detections]]]:
        for p, jumps in prepared():
            yield p, jumps, pool.submit(proc.detect, p)

    writer = _Writer(background, proc.stages, halt) if background else None
    jumps = source.time_jumps
    # in flight: a frame being finished and up to AHEAD × workers submitted after it. A full-size
    # frame takes three times a small one: with only ``workers`` ahead, a stream waited while
    # another detected one (1.67 of 2 cores busy against 1.81, capped to AVX2: README "Speed")
    results = _background(submitted(), halt, "socialnav-source", depth=AHEAD * workers)
    try:
        for p, j, future in results:
            det = future.result()
            if j != jumps:
                jumps = j
                proc.restart_tracking()
            r = proc.finish(p, det)
            if r is not None:
                with proc.stages("write"):
                    for sink in sinks:
                        sink(r)
            if lockstep:
                turn.release()
            if r is None:
                continue
            if writer is not None:
                writer.put(r)
            if max_frames is not None and proc.counts["processed"] >= max_frames:
                return
    finally:
        halt.set()
        results.close()  # joins the source's thread
        pool.shutdown(wait=True, cancel_futures=True)
        if writer is not None:
            writer.close()


_DONE = object()


def _background(
    items: Iterator[Any], halt: threading.Event, name: str, depth: int = 1
) -> Generator[Any]:
    """``items`` iterated in a thread of its own, up to ``depth`` ahead of the caller; an
    exception there is raised here. Ends when ``items`` do or ``halt`` is set (then the thread
    is joined, so nothing reads a source after its caller closed it)."""
    box: queue.Queue[Any] = queue.Queue(depth)
    error: list[BaseException] = []

    def put(item: Any) -> bool:
        while not halt.is_set():
            try:
                box.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put(item):
                    return
        except BaseException as err:  # handed to the caller
            error.append(err)
        finally:
            put(_DONE)
            close = getattr(items, "close", None)
            if close is not None:
                close()

    thread = threading.Thread(target=work, name=name, daemon=True)
    thread.start()
    finished = False
    try:
        while True:
            try:
                item = box.get(timeout=0.05)
            except queue.Empty:
                if halt.is_set() or not thread.is_alive():
                    item = box.get_nowait() if not box.empty() else _DONE
                else:
                    continue
            if item is _DONE:
                break
            yield item
        finished = True
        if error:
            raise error[0]
    finally:
        if not finished or error:  # the caller stopped early, or this thread failed
            halt.set()
        thread.join()


class _Writer:
    """Sinks in a thread of their own, fed in order through a bounded queue: ``put`` waits
    when they lag (nothing is dropped); ``close`` drains the queue and raises what a sink
    raised."""

    def __init__(self, sinks: Sequence[Sink], stages: Stages, halt: threading.Event) -> None:
        self.sinks, self.stages, self.halt = sinks, stages, halt
        self.box: queue.Queue[Any] = queue.Queue(8)
        self.error: list[BaseException] = []
        self.thread = threading.Thread(target=self._work, name="socialnav-write", daemon=True)
        self.thread.start()

    def _work(self) -> None:
        while True:
            r = self.box.get()
            if r is _DONE:
                return
            if self.error:
                continue  # drain after a failure
            try:
                with self.stages("write"):
                    for sink in self.sinks:
                        sink(r)
            except BaseException as err:  # raised by close()
                self.error.append(err)
                self.halt.set()

    def put(self, r: FrameResult) -> None:
        if self.error:
            raise self.error[0]
        self.box.put(r)

    def close(self) -> None:
        self.box.put(_DONE)
        self.thread.join()
        if self.error:
            raise self.error[0]


class BagSink:
    """Writes each cost map and its people into an ``OutputBag``."""

    def __init__(self, bag: OutputBag) -> None:
        self.bag = bag

    def __call__(self, r: FrameResult) -> None:
        c = r.costmap
        if c is None:
            return
        self.bag.write_costmap(
            c.stamp_ns, c.frame_id, c.origin_xy, c.resolution, c.to_occupancy_values()
        )
        self.bag.write_people(c.stamp_ns, c.frame_id, r.people)


class TracksSink:
    """One ``tracks.jsonl`` line per processed frame (README, "Outputs"; docs/architecture.md)."""

    def __init__(self, file: Any, world: str) -> None:
        self.file, self.world = file, world

    def __call__(self, r: FrameResult) -> None:
        self.file.write(_track_line(r.frame.rgbd.stamp_ns, self.world, r.tracks) + "\n")


def _camera_pose(
    tf: TfBuffer,
    frame: SensorFrame,
    calibration: Calibration | None,
    cfg: Config,
    world: str,
    warn: _Warnings,
) -> tuple[Transform, np.ndarray, float, Transform | None] | None:
    """(world ← camera, robot xy, robot heading [rad], world ← scanner at the scan's stamp), or
    None (skipped)."""
    stamp = frame.rgbd.stamp_ns
    cam_frame = frame.rgbd.camera.frame_id
    if calibration is not None:
        robot_xy = np.zeros(2)
        scan_pose = None
        if frame.scan is not None:
            try:
                scan_pose = tf.lookup(cfg.robot_frame, frame.scan.frame_id, frame.scan.stamp_ns)
            except TfLookupError:
                scan_pose = None
        return calibration.pose, robot_xy, 0.0, scan_pose
    try:
        world_from_camera = tf.lookup(world, cam_frame, stamp)
        robot = tf.lookup(world, cfg.robot_frame, stamp)
    except TfLookupError as err:
        if not tf.frames:
            warn("no TF in the recording: pass --calib FILE or --calib auto")
        else:
            warn(f"no camera pose: {type(err).__name__}")
        return None
    scan_pose = _scan_pose(tf, frame.scan, world, stamp)
    yaw = math.atan2(robot.rotation[1, 0], robot.rotation[0, 0])
    return world_from_camera, robot.translation[:2].copy(), yaw, scan_pose


def _scan_pose(tf: TfBuffer, scan: Scan | None, world: str, image_ns: int) -> Transform | None:
    """The scanner at the scan's stamp; at the image's when TF does not reach the scan's yet
    (a frame is handed on as soon as its camera is placed; the scan is within tolerance)."""
    if scan is None:
        return None
    for ns in (scan.stamp_ns, image_ns):
        try:
            return tf.lookup(world, scan.frame_id, ns)
        except TfLookupError:
            continue
    return None


def _goal(tf: TfBuffer, frame: SensorFrame, cfg: Config, world: str) -> np.ndarray | None:
    """The goal in the world frame: ``--goal``, or the recording's, moved into the world frame
    by TF when it was given in another one (None when it cannot be)."""
    if cfg.goal is not None:
        return np.asarray(cfg.goal, dtype=np.float64)
    g = frame.goal
    if g is None:
        return None
    if g.frame_id in ("", world):
        return np.asarray(g.xy, dtype=np.float64)
    try:
        tr = tf.lookup(world, g.frame_id, frame.rgbd.stamp_ns)
    except TfLookupError:
        return None
    return tr.apply(np.array([[g.xy[0], g.xy[1], 0.0]]))[0, :2]
