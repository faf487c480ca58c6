"""``socialnav demo``: the main job on the bundled sample recording, plus hand-placed scenes.

1. The synthetic TIAGo sample recording is made once (``socialnav sample-bag``) into the cache.
2. It is replayed (perception → tracking → social cost map) into ``OUT/replay/`` with a rerun
   recording ``OUT/sample.rrd``.
3. ``OUT/replay.png`` shows one moment of the replay from above, like the paper's Fig. 3: the
   social cost map, the tracked people (memories too), the goal and the paths planned with and
   without the social map; ``OUT/scenes/*.png`` shows the model on hand-placed scenes.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from costmap.evaluate import check_path, plan_scene
from costmap.scenes import Scene
from socialnav.viz.figures import draw_scene

__all__ = ["DEMO_SCENES", "run_demo"]


def _queue(goal: tuple[float, float], direction_deg: float, n: int) -> tuple[np.ndarray, ...]:
    """A slightly irregular queue of n people behind ``goal``, extending towards ``direction``."""
    a = np.deg2rad(direction_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-u[1], u[0]])
    s = 0.9 + np.cumsum(np.r_[0.0, np.tile([1.0, 0.8, 1.2], n)[: n - 1]])
    lateral = np.tile([0.0, 0.2, -0.15, 0.1], n)[:n]
    return np.asarray(goal, dtype=float), np.asarray(goal) + s[:, None] * u + lateral[:, None] * v


def _arc_queue(
    goal: tuple[float, float], direction_deg: float, n: int, spacing: float, drift: float
) -> tuple[np.ndarray, np.ndarray]:
    """n people ``spacing`` apart along an arc leaving ``goal`` towards ``direction`` that
    drifts ``drift`` sideways 10 m along (0: a straight, evenly spaced queue)."""
    a = np.deg2rad(direction_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-u[1], u[0]])
    s = spacing * np.arange(1, n + 1)
    if drift == 0:
        along, side = s, np.zeros(n)
    else:
        radius = (100.0 + drift**2) / (2.0 * abs(drift))
        along, side = (
            radius * np.sin(s / radius),
            np.sign(drift) * radius * (1 - np.cos(s / radius)),
        )
    g = np.asarray(goal, dtype=float)
    return g, g + along[:, None] * u + side[:, None] * v


def _group(center: tuple[float, float], n: int, radius: float, phase: float) -> np.ndarray:
    ang = phase + 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _scenes() -> dict[str, tuple[str, Scene]]:
    out: dict[str, tuple[str, Scene]] = {}
    for key, title, goal, direction in (
        ("queue_front", "queue approached from the front", (4.0, 0.5), 0.0),
        ("queue_side", "queue approached from the side", (-3.0, 4.0), 10.0),
        ("queue_back", "queue approached from the back", (9.0, 1.0), 180.0),
    ):
        g, people = _queue(goal, direction, 6)
        out[key] = (title, Scene(people, g, tuple(range(len(people)))))
    for key, title, goal, direction, n, spacing, drift in (
        ("queue_sparse", "a sparse queue: people 2.7 m apart", (-8.0, 4.0), 0.0, 4, 2.7, 0.0),
        (
            "queue_curved",
            "a queue curving along a counter (2.5 m over 10 m)",
            (-2.0, 6.0),
            -20.0,
            10,
            1.1,
            -2.5,
        ),
    ):
        g, people = _arc_queue(goal, direction, n, spacing, drift)
        out[key] = (title, Scene(people, g, tuple(range(len(people)))))
    groups = [
        _group((3.5, 0.5), 4, 0.8, 0.3),
        _group((-4.0, 5.0), 3, 0.7, 1.0),
        _group((2.0, -6.0), 2, 0.6, 0.4),
    ]
    people = np.vstack(groups)
    sizes = np.cumsum([0, *[len(g) for g in groups]])
    out["groups"] = (
        "groups talking between the robot and the goal",
        Scene(
            people,
            np.array([8.0, 1.0]),
            groups=tuple(tuple(range(sizes[i], sizes[i + 1])) for i in range(len(groups))),
        ),
    )
    # the tail 2.2 m inside the grid's edge: a queue's entrance in the grid's last metre can come
    # out sealed (costmap/MODEL.md, limits)
    g, queue = _queue((6.0, 5.0), 100.0, 5)
    grp = _group((3.0, 3.5), 3, 0.75, 0.2)
    passer = np.array([[-6.0, -3.0]])
    people = np.vstack([queue, grp, passer])
    out["mixed"] = (
        "a queue, a group in the way and a passer-by",
        Scene(people, g, tuple(range(5)), ((5, 6, 7),)),
    )
    return out


DEMO_SCENES = _scenes()


def sample_recording(ros1: bool = False) -> Path:
    """The cached sample recording (ROS 2, or with ``ros1`` a ROS 1 .bag), made on first use."""
    from perception.backends import cache_dir
    from sampleworld.sprites import person_sprites
    from sampleworld.world import SAMPLE_VERSION, write_sample

    path = cache_dir() / "sample" / f"tiago_sample_v{SAMPLE_VERSION}{'.bag' if ros1 else ''}"
    if not path.exists():
        print(f"making the sample recording (once) into {path} …")
        write_sample(path, person_sprites(), ros1=ros1)
    return path


def run_demo(out_dir: Path, *, device: str = "cpu") -> list[Path]:
    """Replay the sample recording and draw it; draw the hand-placed scenes. Prints where.

    Args:
        out_dir: the output folder.
        device: where the detector runs (``cpu``, ``cuda``, ``cuda:N``, ``auto``).
    """
    from socialnav.config import Config
    from socialnav.pipeline import FrameResult
    from socialnav.replay.collection import format_summary
    from socialnav.replay.recording import replay_recording
    from socialnav.runtime import load_runtime, rerun_sink

    out_dir.mkdir(parents=True, exist_ok=True)
    cfg = Config(device=device)
    rt = load_runtime(cfg)
    model = rt.model
    print(f"model: {model.arch} ({model.meta.get('command', 'unknown command')})")
    bag = sample_recording()
    rrd = out_dir / "sample.rrd"
    rerun = rerun_sink(replace(cfg, rerun=str(rrd)), bag.name)
    picked: list[FrameResult] = []
    moment = None

    def sink(r: FrameResult) -> None:
        nonlocal moment
        rerun(r)
        if moment is None:
            moment = r.frame.rgbd.stamp_ns + FIGURE_AT_NS
        if r.costmap is not None and r.frame.rgbd.stamp_ns >= moment and not picked:
            picked.append(r)

    try:
        summary = replay_recording(
            [bag], out_dir / "replay", rt.detector, model, force=True, sink=sink
        )
    finally:
        rerun.close()
    summary["output"] = str(out_dir / "replay")
    summary["rerun"] = str(rrd)
    print(format_summary(summary))
    seconds = FIGURE_AT_NS / 1e9
    written = [_draw_moment(out_dir / "replay.png", picked[0], seconds)] if picked else []
    for png in written:
        print(f"{png}: the replay seen from above (tracked people, social cost map, paths)")
    written += _draw_scenes(out_dir / "scenes", model)
    print(f"open the rerun recording with: rerun {rrd}")
    return written


FIGURE_AT_NS = 12_000_000_000  # the replay figure shows the scene 12 s into the recording


def _draw_moment(out: Path, r, seconds: float) -> Path:
    people = np.array([t.xy for t in r.tracks if t.state in ("confirmed", "memory")]).reshape(-1, 2)
    rel = people - r.robot_xy
    goal = None if r.goal_xy is None else r.goal_xy - r.robot_xy
    scene = Scene(rel, goal)
    social = plan_scene(r.costmap.cost, scene) if goal is not None else None
    plain = plan_scene(np.zeros_like(r.costmap.cost), scene) if goal is not None else None
    return draw_scene(
        out,
        rel,
        goal,
        r.costmap.cost,
        social,
        plain,
        f"sample recording at {seconds:.0f} s: {len(rel)} people tracked (robot at the centre)",
        verdicts=None,
    )


def _draw_scenes(out_dir: Path, model) -> list[Path]:
    """One PNG per hand-placed scene."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for key, (title, scene) in DEMO_SCENES.items():
        cost = model.predict(scene.people, scene.goal)
        social = plan_scene(cost, scene)
        plain = plan_scene(np.zeros_like(cost), scene)
        verdicts = (check_path(social, scene), check_path(plain, scene))
        png = draw_scene(
            out_dir / f"{key}.png",
            scene.people,
            scene.goal,
            cost,
            social,
            plain,
            title,
            verdicts=verdicts,
        )
        written.append(png)
        print(
            f"{png}: {title}: with social map "
            f"{verdicts[0] or 'follows the norms'}; without: {verdicts[1] or 'follows the norms'}"
        )
    return written
