"""How far the model generalises beyond the paper's stated limits (a report, not a gate).

    .venv/bin/python scripts/generalisation.py [--model PATH] [--n 200]

Families: curved queues (the axis drifts sideways up to 1.5 m along a bend, on top of the
±0.5 m per-person deviation), queue spacing up to 3 m, and groups close to the goal. The success
criteria are those of ``socialnav eval``.
"""

from __future__ import annotations

import argparse

import numpy as np

from costmap.evaluate import evaluate_costs
from costmap.geometry import convex_region, region_distance
from costmap.model import load_model
from costmap.scenes import GroupParams, QueueParams, Scene, SceneParams, sample_scene


def _goal_group_distance(s: Scene) -> float:
    if s.goal is None or not s.groups:
        return np.inf
    return min(
        float(region_distance(s.goal[None], convex_region(s.people[list(g)]))[0]) for g in s.groups
    )


FAMILIES = {
    "curved queue (bend ≤ 1.5 m)": (
        SceneParams(queue=QueueParams(n_people=(4, 12), bend=1.5)),
        lambda s: True,
    ),
    "queue spacing 1.5–2.0 m": (
        SceneParams(queue=QueueParams(n_people=(2, 8), spacing=(1.5, 2.0))),
        lambda s: True,
    ),
    "queue spacing 2.0–2.5 m": (
        SceneParams(queue=QueueParams(n_people=(2, 7), spacing=(2.0, 2.5))),
        lambda s: True,
    ),
    "queue spacing 2.5–3.0 m": (
        SceneParams(queue=QueueParams(n_people=(2, 6), spacing=(2.5, 3.0))),
        lambda s: True,
    ),
    "group 0.45–1.0 m from the goal": (
        SceneParams(
            groups=GroupParams(n_groups=(2, 5), n_people=(2, 5)),
            goal_group_clearance=0.45,
        ),
        lambda s: _goal_group_distance(s) < 1.0,
    ),
    "queue + group ≤ 2.5 m from the goal": (
        SceneParams(
            queue=QueueParams(n_people=(2, 9)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 4)),
            goal_group_clearance=0.45,
        ),
        lambda s: _goal_group_distance(s) < 2.5,
    ),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", help="weights (default: the shipped model)")
    ap.add_argument("--n", type=int, default=200, help="scenes per family")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--only", default="", help="run the families whose name contains this")
    args = ap.parse_args()
    model = load_model(args.model)
    rng = np.random.default_rng(args.seed)
    print(f"{'family':36s} {'samples':>7s} {'ours %':>7s} {'no social map %':>16s}")
    for name, (params, keep) in FAMILIES.items():
        if args.only not in name:
            continue
        scenes: list[Scene] = []
        for _ in range(50 * args.n):
            s = sample_scene(rng, params)
            if keep(s):
                scenes.append(s)
                if len(scenes) == args.n:
                    break
        costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
        ours = evaluate_costs(costs, scenes, workers=2)
        none = evaluate_costs(np.zeros_like(costs), scenes, workers=2)
        print(
            f"{name:36s} {len(scenes):7d} {ours.success_rate:7.2f} {none.success_rate:16.2f}"
            f"   {ours.failures() or ''}"
        )


if __name__ == "__main__":
    main()
