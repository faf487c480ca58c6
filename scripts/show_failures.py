"""Draw the scenes a model fails on: cost map, label outline, people, goal and the planned path.

Cost map in magma, the label's outline in cyan, queued people green, groups blue, others white,
the goal a yellow star, the robot a white square, the planned path red; titles say why.

    .venv/bin/python scripts/show_failures.py --weights costmap/weights/sunet.safetensors \
        --set queue-groups --out /tmp/failures.png [--max 12] [--n 600 --seed 12345]

``--n`` and ``--seed`` draw fresh scenes of the set's generator instead of the stored set (as
``socialnav eval --n N --seed S``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from costmap.errors import CostmapError
from costmap.evaluate import evaluate_costs, plan_scene
from costmap.grid import GRID
from costmap.io import load_test_set
from costmap.model import load_model
from costmap.scenes import label


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=None)
    ap.add_argument("--set", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--max", type=int, default=12)
    ap.add_argument("--n", type=int, default=None, help="the first N scenes")
    ap.add_argument("--seed", type=int, default=None, help="fresh scenes from this seed")
    a = ap.parse_args()
    try:
        model = load_model(a.weights)
        scenes = load_test_set(a.set, a.n, a.seed)
    except CostmapError as e:
        print(f"show_failures: error: {e}", file=sys.stderr)
        sys.exit(2)
    costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
    reasons = evaluate_costs(costs, scenes, workers=2).reasons
    fails = [(i, why) for i, why in enumerate(reasons) if why]
    print(f"{a.set}: {len(fails)} of {len(scenes)} failed")
    fails = fails[: a.max]
    if not fails:
        return
    cols = min(4, len(fails))
    rows = math.ceil(len(fails) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4 * rows), squeeze=False)
    half = GRID.size * GRID.resolution / 2
    ext = (-half, half, -half, half)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (i, why) in zip(axes.flat, fails):
        s = scenes[i]
        ax.imshow(costs[i], origin="lower", extent=ext, cmap="magma", vmin=0, vmax=1)
        ax.contour(
            label(s), levels=[0.5], origin="lower", extent=ext, colors="cyan", linewidths=0.6
        )
        q = list(s.queue)
        g = [m for grp in s.groups for m in grp]
        other = [k for k in range(len(s.people)) if k not in q and k not in g]
        for idx, col in ((q, "lime"), (g, "deepskyblue"), (other, "white")):
            if idx:
                ax.plot(*s.people[idx].T, "o", color=col, ms=3)
        if s.goal is not None:
            ax.plot(*s.goal, "*", color="yellow", ms=10)
            path = plan_scene(costs[i], s)
            if path is not None:
                ax.plot(*path.T, "-", color="red", lw=1)
        ax.plot(0, 0, "s", color="white", ms=4)
        ax.set_title(f"#{i}: {why}", fontsize=8)
        ax.axis("on")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(a.out, dpi=80)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
