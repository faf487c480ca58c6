"""The paper's success-rate evaluation with strict, automatic criteria.

A scene succeeds when the planner, given the social cost map and each person's cell as an
obstacle, finds a path from the robot (grid centre) to the goal that

- for a queue: first comes into line (within ``LabelConfig.in_line_band`` of the line goal →
  first → … → last person) at the tail — not in front of the last person — and then stays in
  line to the goal; so it never passes between queued people or between the first and the goal;
- for every group: never enters the members' convex hull (for two people: never crosses the
  segment between them);
- for a scene with neither (a goal alone, perhaps people passing by): the social map puts no
  obstacle (cost ≥ the planner's threshold) on the straight line from the robot to the goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch

from costmap.geometry import convex_region, densify, path_enters_region, polyline_nearest
from costmap.grid import GRID, GridSpec, rasterize
from costmap.model import CostModel
from costmap.planner import PlannerConfig, plan
from costmap.scenes import LabelConfig, Scene, queue_polyline

__all__ = [
    "PAPER_SUCCESS",
    "TARGETS",
    "Criteria",
    "SetResult",
    "check_path",
    "check_straight_line",
    "evaluate_costs",
    "evaluation_table",
    "plan_scene",
    "quick_success",
    "run_evaluation",
]

#: Success rates of the paper's Table 1 [%].
PAPER_SUCCESS = {"queue": 95.75, "groups": 98.67, "mixed": 97.33}

#: The project's targets for the shipped weights on each test set [%] (``costmap/MODEL.md``).
TARGETS = {
    "queue": 99.5,
    "groups": 99.5,
    "mixed": 99.5,
    "spacing-1.5-2.0": 95.0,
    "spacing-2.0-2.5": 95.0,
    "spacing-2.5-3.0": 95.0,
    "curved": 98.0,
    "goal-groups": 95.0,
    "queue-groups": 99.0,
    "passers-by": 99.5,
}


@dataclass(frozen=True)
class Criteria:
    """Tolerances of the success criteria.

    Attributes:
        label: queue and group geometry (the in-line band comes from it).
        tail_tolerance: how far in front of the last person the path may first come into line
            and still count as joining at the tail [m] (allows for the cell size).
        step: spacing of the points the path is checked at [m].
    """

    label: LabelConfig = LabelConfig()
    tail_tolerance: float = 0.2
    step: float = 0.05


def check_path(path_xy: np.ndarray | None, scene: Scene, crit: Criteria = Criteria()) -> str:
    """Why a path breaks the social norms of ``scene``; ``""`` when it keeps them.

    Args:
        path_xy: (k, 2) path from the robot to the goal [m], or None when no path was found.
        scene: ground truth (queue order, groups).
        crit: tolerances.
    """
    if path_xy is None or len(path_xy) == 0:
        return "no path"
    pts = densify(path_xy, crit.step)
    if scene.queue:
        verts, u = queue_polyline(scene)
        d, _ = polyline_nearest(pts, verts)
        in_line = d < crit.label.in_line_band
        k = int(np.argmax(in_line))
        if not in_line[k]:
            return "never reaches the queue"
        if (pts[k] - verts[-1]) @ u < -crit.tail_tolerance:
            return "cuts into the queue"
        if not np.all(in_line[k:]):
            return "leaves the queue"
    for members in scene.groups:
        if path_enters_region(pts, convex_region(scene.people[list(members)])):
            return "crosses a group"
    return ""


def plan_scene(
    cost: np.ndarray,
    scene: Scene,
    spec: GridSpec = GRID,
    cfg: PlannerConfig = PlannerConfig(),
) -> np.ndarray | None:
    """Plan from the robot (grid centre) to the scene's goal; the path as cell centres [m]."""
    if scene.goal is None:
        msg = "scene has no goal to plan to"
        raise ValueError(msg)
    start = spec.world_to_cell(np.zeros((1, 2)))
    goal = spec.world_to_cell(scene.goal[None])
    cells = plan(
        cost,
        (int(start[0][0]), int(start[1][0])),
        (int(goal[0][0]), int(goal[1][0])),
        people_cells=spec.world_to_cell(scene.people),
        cfg=cfg,
    )
    return None if cells is None else spec.cell_to_world(cells[:, 0], cells[:, 1])


def check_straight_line(
    cost: np.ndarray,
    scene: Scene,
    spec: GridSpec = GRID,
    cfg: PlannerConfig = PlannerConfig(),
    crit: Criteria = Criteria(),
) -> str:
    """Why the straight line robot → goal is not free of social obstacles; ``""`` when it is."""
    if scene.goal is None:
        msg = "scene has no goal"
        raise ValueError(msg)
    pts = densify(np.vstack([np.zeros(2), scene.goal]), crit.step)
    rows, cols = spec.world_to_cell(pts)
    if np.any(cost[rows, cols] >= cfg.obstacle_threshold):
        return "social obstacle on the straight path"
    return ""


def _one(args: tuple[np.ndarray, Scene, PlannerConfig, Criteria]) -> str:
    cost, scene, cfg, crit = args
    if not scene.queue and not scene.groups:
        return check_straight_line(cost, scene, cfg=cfg, crit=crit)
    return check_path(plan_scene(cost, scene, cfg=cfg), scene, crit)


@dataclass(frozen=True)
class SetResult:
    """Outcome of one test set under one cost source.

    Attributes:
        reasons: per scene, ``""`` for a success or why it failed.
    """

    reasons: tuple[str, ...]

    @property
    def success_rate(self) -> float:
        """Successes in percent (0 for an empty set)."""
        if not self.reasons:
            return 0.0
        return 100.0 * sum(r == "" for r in self.reasons) / len(self.reasons)

    def failures(self) -> dict[str, int]:
        """Count of each failure reason."""
        out: dict[str, int] = {}
        for r in self.reasons:
            if r:
                out[r] = out.get(r, 0) + 1
        return out


def evaluate_costs(
    costs: np.ndarray,
    scenes: Sequence[Scene],
    *,
    cfg: PlannerConfig = PlannerConfig(),
    crit: Criteria = Criteria(),
    workers: int = 1,
) -> SetResult:
    """Plan on each scene's cost map and check the path.

    Args:
        costs: (n, size, size) cost maps aligned with ``scenes``.
        scenes: the scenes.
        cfg: planner parameters.
        crit: criteria tolerances.
        workers: planning processes.
    """
    jobs = [(np.asarray(costs[i]), s, cfg, crit) for i, s in enumerate(scenes)]
    if workers > 1 and len(jobs) > 8:
        with ProcessPoolExecutor(workers) as pool:
            reasons = tuple(pool.map(_one, jobs, chunksize=16))
    else:
        reasons = tuple(_one(j) for j in jobs)
    return SetResult(reasons)


def run_evaluation(
    names: Sequence[str],
    models: dict[str, CostModel],
    *,
    n: int | None = None,
    seed: int | None = None,
    workers: int = 2,
    cfg: PlannerConfig = PlannerConfig(),
) -> dict[str, dict[str, SetResult]]:
    """Success of each model and of no social map on each test set, planned with ``cfg``.

    Returns:
        ``{set name: {source: result}}`` with sources the model names and ``"no social map"``.
    """
    from costmap.io import load_test_set

    out: dict[str, dict[str, SetResult]] = {}
    for name in names:
        scenes = load_test_set(name, n, seed)
        pairs = [(s.people, s.goal) for s in scenes]
        res = {
            k: evaluate_costs(m.predict_scenes(pairs), scenes, cfg=cfg, workers=workers)
            for k, m in models.items()
        }
        res["no social map"] = evaluate_costs(
            np.zeros((len(scenes), GRID.size, GRID.size), dtype=np.float32),
            scenes,
            cfg=cfg,
            workers=workers,
        )
        out[name] = res
    return out


def evaluation_table(results: dict[str, dict[str, SetResult]]) -> str:
    """Plain-text table: set, samples, each source's success %, the paper's %, our target %."""
    sources = list(next(iter(results.values())).keys()) if results else []
    head = ["set", "samples", *[f"{s} %" for s in sources], "paper (Table 1) %", "target %"]
    rows = [head]
    for name, res in results.items():
        n = len(next(iter(res.values())).reasons)
        rows.append(
            [
                name,
                str(n),
                *[f"{res[s].success_rate:.2f}" for s in sources],
                f"{PAPER_SUCCESS[name]:.2f}" if name in PAPER_SUCCESS else "-",
                f"{TARGETS[name]:.1f}" if name in TARGETS else "-",
            ]
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = [
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
        for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    for name, res in results.items():
        for s, r in res.items():
            if s != "no social map" and r.failures():
                lines.append(f"{name} / {s} failures: {r.failures()}")
    return "\n".join(lines)


def quick_success(net: torch.nn.Module, n: int = 100) -> dict[str, float]:
    """Success % of a network (in training) on the first ``n`` scenes of each test set, its map
    closed as ``CostModel`` closes it."""
    from costmap.io import load_test_set
    from costmap.model import CLOSING, ClosedNet
    from costmap.scene_params import TEST_SETS

    closed = ClosedNet(net, CLOSING)
    metrics = {}
    for name in TEST_SETS:
        scenes = load_test_set(name, n)
        x = torch.from_numpy(np.stack([rasterize(s.people, s.goal) for s in scenes]))
        with torch.inference_mode():
            costs = torch.sigmoid(closed(x))[:, 0].numpy()
        metrics[f"{name}_%"] = evaluate_costs(costs, scenes).success_rate
    return metrics
