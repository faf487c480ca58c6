"""The replay pipeline: recording → perception → tracking → social cost map → outputs.

``replay_recording`` streams one recording (bounded memory) and writes, under a temporary name
renamed only when complete:

- ``bag/``: a ROS 2 bag (mcap) with ``/social_costmap`` and ``/social_costmap/people``;
- ``tracks.jsonl``: one line per processed frame (DESIGN.md);
- ``summary.json``: frames read, processed and skipped (with reasons), detections, tracks and
  the time spent in each stage.

Frames that cannot be used (no camera pose, time going backwards, undecodable images …) are
skipped and counted with their reason; a warning is printed once per reason.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bags.reader import Recording, SensorFrame, SyncConfig
from bags.writer import OutputBag, publish, staging_dir
from calib.calibfile import Calibration, read_calibration
from calib.errors import CalibError, TfLookupError
from calib.records import Scan
from calib.tf import TfBuffer
from calib.transform import Transform
from costmap.grid import GRID, SocialCostmap, rasterize
from costmap.model import CostModel
from perception.detector import Detections, Detector
from perception.localize import LocalizeConfig, localize
from tracking.tracker import CONFIRMED, MEMORY, Track, Tracker, TrackerConfig, TrackingError

__all__ = [
    "FrameProcessor",
    "FrameResult",
    "ReplayConfig",
    "ReplayError",
    "Stages",
    "calibration_file",
    "replay_recording",
]

STAGES = ("decode", "pose", "detect", "localise", "track", "grid", "network", "write")


class ReplayError(Exception):
    """A recording cannot be replayed at all (printed as one line by the CLI)."""


@dataclass(frozen=True)
class ReplayConfig:
    """What to replay and how.

    Attributes:
        profile: topic profile (``auto``, ``tiago-ros1``, ``tiago-ros2``).
        topics: role → topic overrides.
        calib: a calibration YAML file, ``"auto"`` (floor estimate), or None (use TF).
        goal_xy: goal in the world frame, overriding the recording's goal topic.
        world_frame: the fixed frame of tracks and cost maps.
        robot_frame: the robot's base frame (the grid's centre).
        every: run the network on every N-th processed frame.
        sync: stream matching.
        localize: perception's localisation parameters.
        tracker: tracking parameters.
    """

    profile: str = "auto"
    topics: dict[str, str] = field(default_factory=dict)
    calib: str | None = None
    goal_xy: tuple[float, float] | None = None
    world_frame: str = "odom"
    robot_frame: str = "base_footprint"
    every: int = 1
    sync: SyncConfig = SyncConfig()
    localize: LocalizeConfig = LocalizeConfig()
    tracker: TrackerConfig = TrackerConfig()


class Stages:
    """Seconds spent per pipeline stage."""

    def __init__(self) -> None:
        self.seconds: Counter[str] = Counter()

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0


@dataclass(frozen=True)
class FrameResult:
    """Everything the pipeline knows after one frame (handed to sinks such as rerun).

    ``people`` (n, 2) are the confirmed and remembered tracks the cost map was made from, in
    the world frame; ``costmap`` is None on frames where the network did not run.
    """

    frame: SensorFrame
    world_from_camera: Transform
    robot_xy: np.ndarray
    detections: Detections
    observations: list
    tracks: list[Track]
    people: np.ndarray
    costmap: SocialCostmap | None
    goal_xy: np.ndarray | None
    scan_pose: Transform | None


class _Warnings:
    """Skip reasons, counted; each printed once."""

    def __init__(self, name: str, quiet: bool) -> None:
        self.name, self.quiet = name, quiet
        self.counts: Counter[str] = Counter()

    def __call__(self, reason: str) -> None:
        if reason not in self.counts and not self.quiet:
            print(f"warning: {self.name}: {reason} (skipping such frames)", file=sys.stderr)
        self.counts[reason] += 1


def calibration_file(cfg: ReplayConfig) -> Calibration | None:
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


def _floor_calibration(cfg: ReplayConfig, rec: Recording) -> Calibration:
    """``--calib auto``: the camera pose from the floor in the first frames."""
    from socialnav.calibrate import calibrate

    try:
        report = calibrate(rec.paths, robot_frame=cfg.robot_frame, sync=cfg.sync)
    except CalibError as err:
        msg = f"--calib auto: {err}"
        raise ReplayError(msg) from err
    return report.calibration()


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
        cfg: ReplayConfig = ReplayConfig(),
        calibration: Calibration | None = None,
        *,
        name: str = "live",
        quiet: bool = False,
    ) -> None:
        self.detector, self.model, self.cfg, self.calibration = detector, model, cfg, calibration
        self.name, self.quiet = name, quiet
        self.world = cfg.robot_frame if calibration is not None else cfg.world_frame
        self.warn = _Warnings(name, quiet)
        self.stages = Stages()
        self.tracker = Tracker(cfg.tracker)
        self.counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.ids: set[int] = set()
        self.had_goal = False
        self._told_no_goal = False

    def restart_tracking(self) -> None:
        """Forget every track (time jumped back: a looped bag, a simulator reset)."""
        self.tracker = Tracker(self.cfg.tracker)

    def process(self, frame: SensorFrame, tf: TfBuffer) -> FrameResult | None:
        """Run one frame; None when it is skipped (the reason is counted in ``warn``)."""
        cfg, stages = self.cfg, self.stages
        self.counts["read"] += 1
        stamp = frame.rgbd.stamp_ns
        with stages("pose"):
            pose = _camera_pose(tf, frame, self.calibration, cfg, self.world, self.warn)
        if pose is None:
            return None
        world_from_camera, robot_xy, scan_pose = pose
        with stages("detect"):
            det = self.detector.detect(frame.rgbd.rgb)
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
        with stages("track"):
            try:
                tracks = self.tracker.update(
                    stamp,
                    obs,
                    frame.scan if scan_pose is not None else None,
                    scan_pose,
                    None
                    if math.isinf(det.reach)
                    else (world_from_camera.translation[:2], det.reach),
                )
            except TrackingError as err:
                self.warn(str(err).split(":")[0])
                return None
        self.counts["processed"] += 1
        self.counts["detections"] += len(det)
        self.counts["observations"] += len(obs)
        self.ids.update(t.id for t in tracks if t.state != "tentative")
        goal = _goal(tf, frame, cfg, self.world)
        self.had_goal = self.had_goal or goal is not None
        if goal is None and not self._told_no_goal and not self.quiet:
            self._told_no_goal = True
            print(
                f"note: {self.name}: no goal yet (no --goal, none on the goal topic): "
                "no queue can be recognised until there is one",
                file=sys.stderr,
            )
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
            frame, world_from_camera, robot_xy, det, obs, tracks, people, costmap, goal, scan_pose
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
            "memories_cleared_by_lidar": len(self.tracker.cleared),
            "goal": "given"
            if self.cfg.goal_xy
            else ("from the recording" if self.had_goal else "none (no queue can be recognised)"),
            "seconds": {k: round(self.stages.seconds[k], 4) for k in STAGES},
            "wall_seconds": round(wall, 3),
            "fps": round(counts["processed"] / wall, 2) if wall > 0 else 0.0,
        }


def replay_recording(
    paths: list[Path],
    out: Path,
    detector: Detector,
    model: CostModel,
    cfg: ReplayConfig = ReplayConfig(),
    *,
    force: bool = False,
    progress: bool = True,
    quiet: bool = False,
    sink: Callable[[FrameResult], None] | None = None,
    max_frames: int | None = None,
) -> dict[str, Any]:
    """Replay one recording into ``out`` (see the module docstring); returns the summary.

    Raises:
        ReplayError: ``out`` exists without ``force``, or the calibration cannot be had.
        bags.errors.BagError: the recording cannot be read.
    """
    from tqdm import tqdm

    out = Path(out)
    if out.exists() and not force:
        msg = f"{out} exists; pass --force to replace it"
        raise ReplayError(msg)
    for p in paths:
        src = Path(p).resolve()
        if out.resolve() == src or src in out.resolve().parents:
            msg = f"refusing to write {out} into the input recording {p}"
            raise ReplayError(msg)
    stage = staging_dir(out)
    shutil.rmtree(stage, ignore_errors=True)
    tmp = stage / out.name
    tmp.mkdir(parents=True)
    name = paths[0].name
    t_start = time.perf_counter()
    try:
        calibration = calibration_file(cfg)
        camera = calibration.camera if calibration is not None else None
        with Recording(
            paths, profile=cfg.profile, topics=cfg.topics, sync=cfg.sync, camera=camera
        ) as rec:
            if cfg.calib == "auto":
                calibration = _floor_calibration(cfg, rec)
            proc = FrameProcessor(detector, model, cfg, calibration, name=name, quiet=quiet)
            stages, world = proc.stages, proc.world
            bar = tqdm(desc=name, unit="frame", disable=not progress, leave=True)
            with (
                OutputBag(tmp / "bag", inputs=tuple(paths)) as bag,
                open(tmp / "tracks.jsonl", "w") as tracks_file,
            ):
                frames = rec.frames()
                while True:
                    with stages("decode"):
                        frame = next(frames, None)
                    if frame is None:
                        break
                    r = proc.process(frame, rec.tf)
                    if r is None:
                        continue
                    stamp = frame.rgbd.stamp_ns
                    with stages("write"):
                        if r.costmap is not None:
                            bag.write_costmap(
                                stamp,
                                world,
                                r.costmap.origin_xy,
                                r.costmap.resolution,
                                r.costmap.to_occupancy_values(),
                            )
                            bag.write_people(stamp, world, r.people)
                        tracks_file.write(_track_line(stamp, world, r.tracks) + "\n")
                    if sink is not None:
                        sink(r)
                    bar.update(1)
                    bar.set_postfix(
                        people=sum(t.state != "tentative" for t in r.tracks), refresh=False
                    )
                    if max_frames is not None and proc.counts["processed"] >= max_frames:
                        break
                bar.close()
                skipped = Counter(rec.skipped)
        summary = {
            "recording": [str(p) for p in paths],
            **proc.summary(skipped, time.perf_counter() - t_start),
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    publish(stage, out)
    return summary


def _camera_pose(
    tf: TfBuffer,
    frame: SensorFrame,
    calibration: Calibration | None,
    cfg: ReplayConfig,
    world: str,
    warn: _Warnings,
) -> tuple[Transform, np.ndarray, Transform | None] | None:
    """(world ← camera, robot xy, world ← scanner at the scan's stamp), or None (skipped)."""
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
        return calibration.pose, robot_xy, scan_pose
    try:
        world_from_camera = tf.lookup(world, cam_frame, stamp)
        robot = tf.lookup(world, cfg.robot_frame, stamp)
    except TfLookupError as err:
        if not tf.frames:
            warn("no TF in the recording: pass --calib FILE or --calib auto")
        else:
            warn(f"no camera pose: {type(err).__name__}")
        return None
    scan_pose = _scan_pose(tf, frame.scan, world)
    return world_from_camera, robot.translation[:2].copy(), scan_pose


def _scan_pose(tf: TfBuffer, scan: Scan | None, world: str) -> Transform | None:
    if scan is None:
        return None
    try:
        return tf.lookup(world, scan.frame_id, scan.stamp_ns)
    except TfLookupError:
        return None


def _goal(tf: TfBuffer, frame: SensorFrame, cfg: ReplayConfig, world: str) -> np.ndarray | None:
    """The goal in the world frame: ``--goal``, or the recording's, moved into the world frame
    by TF when it was given in another one (None when it cannot be)."""
    if cfg.goal_xy is not None:
        return np.asarray(cfg.goal_xy, dtype=np.float64)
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
