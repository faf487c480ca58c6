"""The closed loop with the whole pipeline: rendered RGB-D frames and laser scans of the simulated
world (``sim.rendered.SimView``) through YOLOv8, the floor, the Kalman tracks with lidar-cleared
memory and the network (``socialnav.pipeline.FrameProcessor``, the replay's and the live node's),
each episode written as a ROS 2 recording that ``socialnav replay`` and rerun open afterwards.

The recording holds what the robot's sensors gave (``/tf_static``, ``/tf`` at every frame,
``camera_info``, colour, depth, the scan, the goal) and the ground truth
(``/ground_truth/people``), the topics of the sample recording, so a replay of it makes the
maps the robot drove on, cell for cell (tested).
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from bags.frames import Goal, SensorFrame
from calib.records import RgbdFrame, Scan
from calib.tf import TfBuffer
from calib.transform import Transform
from sim.episode import PIPELINE, Episode, run_episode
from sim.world import World, make_world
from socialnav.config import Config
from socialnav.pipeline import FrameProcessor
from tracking.tracker import Track

__all__ = ["PipelinePerception", "run_pipeline_episode", "run_pipeline_set"]

T0 = 1_700_000_000 * 1_000_000_000  # stamp of an episode's start (as the sample's) [ns]


class PipelinePerception:
    """``sim.episode.Perception`` through the whole pipeline, recording what it sensed.

    Args:
        world: the episode's world (its walls make the rendered room).
        seed: the sensor noise's seed.
        detector, model: the runtime's (``socialnav.runtime.load_runtime``).
        sprites: person photographs (``sampleworld.sprites.person_sprites``).
        out: the recording to write (a ROS 2 bag folder), or None.
        cfg: the pipeline's configuration (its tracker, localisation, thresholds).
    """

    def __init__(
        self,
        world: World,
        seed: int,
        detector: Any,
        model: Any,
        sprites: list[Any],
        out: Path | None = None,
        cfg: Config = Config(),
    ) -> None:
        from sim.rendered import SimView

        self.view = SimView(sprites, world, seed)
        self.rng = np.random.default_rng([seed, 104729])
        self.proc = FrameProcessor(detector, model, cfg, name=f"{world.name}:{seed}", quiet=True)
        self.tf = TfBuffer()
        for parent, child, tr in self.view.static_transforms():
            tr = Transform.from_quat(tr.translation, tr.quat)
            self.tf.set_transform(parent, child, T0, tr, static=True)
        self.goal = Goal(T0, "odom", np.asarray(world.goal, dtype=np.float64))
        self.results: list[Any] = []
        self.tracks: list[Track] = []
        self.out = out
        self._writer: Any = None
        if out is not None:
            self._open(out)

    def _open(self, out: Path) -> None:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        from bags.messages import MessageFactory
        from bags.reader import PROFILES, typestore_for
        from bags.writer import staging_dir

        # an earlier recording there is replaced only once this one is complete (``publish``)
        self._store = typestore_for(False)
        self._f = MessageFactory(self._store, False)
        self._profile = PROFILES["tiago-ros2"]
        self._stage = staging_dir(out)
        shutil.rmtree(self._stage, ignore_errors=True)
        self._stage.mkdir(parents=True)
        self._writer = Writer2(self._stage / out.name, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        f = self._f
        static = [(p, c, T0, tr) for p, c, tr in self.view.static_transforms()]
        self._put(self._profile.tf_static, T0, f.tf(static))
        goal = Transform(np.eye(3), np.array([*self.goal.xy, 0.0]))
        self._put(self._profile.goal, T0, f.pose_stamped(T0, "odom", goal))

    def _put(self, topic: str | None, ns: int, msg: Any) -> None:
        assert topic is not None  # the TIAGo profile names every role
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_connection(
                topic, msg.__msgtype__, typestore=self._store
            )
        self._writer.write(self._conns[topic], ns, self._f.serialize(msg))

    def sense(
        self, k: int, stamp_ns: int, world: World, pose: tuple[float, float, float], pan: float
    ) -> list[Track]:
        from sampleworld.world import GROUND_TRUTH_TOPIC

        ns = T0 + stamp_ns
        view = self.view
        view.show(world, pose, pan)
        # as a message carries them (a quaternion): the replay of the recording reads the same
        dynamic = [
            (a, b, Transform.from_quat(tr.translation, tr.quat))
            for a, b, tr in view.dynamic_transforms(ns)
        ]
        for parent, child, tr in dynamic:
            self.tf.set_transform(parent, child, ns, tr)
        rgb, z = view.sensor_frame(ns, self.rng)
        # as a LaserScan message carries it (angles and limits in float32): the replay reads
        # the same, and the people it finds in it are where the loop found them
        scan = _as_sent(view.scan(ns, self.rng))
        if self._writer is not None:
            f, p = self._f, self._profile
            optical = view.frames.optical
            self._put(p.tf, ns, f.tf([(a, b, ns, tr) for a, b, tr in dynamic]))
            # the scan before the images: a replay pairs it with them (no wait for a first scan)
            self._put(p.scan, ns, f.scan(scan))
            self._put(p.camera_info, ns, f.camera_info(ns, view.camera))
            self._put(p.rgb, ns, f.image(ns, optical, rgb, "rgb8"))
            self._put(p.depth, ns, f.image(ns, optical, z, "32FC1"))
            truth = np.column_stack([world.positions(), [a.height for a in view.people]])
            self._put(GROUND_TRUTH_TOPIC, ns, f.pose_array(ns, "odom", truth.reshape(-1, 3)))
        frame = SensorFrame(RgbdFrame(ns, rgb, z, view.camera), scan, self.goal)
        result = self.proc.process(frame, self.tf)
        if result is not None:
            self.results.append(result)
            self.tracks = list(result.tracks)
        return self.tracks

    def close(self) -> None:
        """Finish the recording (renamed into place when complete)."""
        if self._writer is None:
            return
        from bags.writer import publish

        assert self.out is not None
        self._writer.close()
        self._writer = None
        publish(self._stage, self.out)
        shutil.rmtree(self._stage, ignore_errors=True)


def run_pipeline_episode(
    scenario: str,
    seed: int,
    runtime: Any,
    sprites: list[Any],
    out: Path | None = None,
    *,
    record: bool = False,
) -> tuple[Episode, PipelinePerception]:
    """One episode under ``ours-pipeline``; its recording in ``out`` (when given)."""
    world = make_world(scenario, seed)
    perception = PipelinePerception(
        world, seed, runtime.detector, runtime.model, sprites, out, SIM_CONFIG
    )
    try:
        ep = run_episode(
            scenario, seed, PIPELINE, runtime.model, record=record, perception=perception
        )
    finally:
        perception.close()
    return ep, perception


#: The pipeline as the simulation runs it: people from the laser as well as the camera (its
#: world has walls and people only, no furniture to take for legs; ``perception.laser``). A
#: recorded episode replays to the same maps with ``socialnav replay --laser-people``.
SIM_CONFIG = Config(laser_people=True)


def _as_sent(scan: Scan) -> Scan:
    """``scan`` with the fields a ``sensor_msgs/LaserScan`` holds in float32 rounded to it."""

    def f32(v: float) -> float:
        return float(np.float32(v))

    return replace(
        scan,
        angle_min=f32(scan.angle_min),
        angle_increment=f32(scan.angle_increment),
        range_min=f32(scan.range_min),
        range_max=f32(scan.range_max),
    )


_WORKER: dict[str, Any] = {}


def _init(cpus: int) -> None:
    from sampleworld.sprites import person_sprites
    from socialnav.runtime import load_runtime

    _WORKER["runtime"] = load_runtime(Config(), cpus=cpus)
    _WORKER["sprites"] = person_sprites()


def _run(task: tuple[str, int, str | None]) -> dict[str, Any]:
    scenario, seed, out = task
    ep, _ = run_pipeline_episode(
        scenario,
        seed,
        _WORKER["runtime"],
        _WORKER["sprites"],
        None if out is None else Path(out),
    )
    return asdict(ep.metrics)


def run_pipeline_set(
    plan: Sequence[tuple[str, int]],
    out: Path | None,
    *,
    jobs: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Episodes (scenario, seed) under ``ours-pipeline`` in ``jobs`` processes of one CPU
    each; each one's recording in ``out/recordings/<scenario>-<seed>/`` (none without ``out``)."""
    from sim.batch import run_tasks

    tasks = [(s, k, None if out is None else str(out / "recordings" / f"{s}-{k}")) for s, k in plan]
    rows = run_tasks(
        tasks, _run, _init, (1,), jobs=jobs, progress=progress, desc="episodes (pipeline)"
    )
    order = {(s, k): i for i, (s, k) in enumerate(plan)}
    rows.sort(key=lambda r: order[(r["scenario"], r["seed"])])
    return rows
