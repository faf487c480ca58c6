"""The robot's way and the queue's people in closed-loop episodes, side by side, as a picture.

    .venv/bin/python scripts/sim_paths.py record queue-side 349 out/qs349.json
    .venv/bin/python scripts/sim_paths.py plot out/qs349-v12.json out/qs349.json --out docs/x.png

``record`` runs one ``ours-perception`` episode with the code it is run with (an older commit's:
``git worktree add /tmp/old REV`` and ``PYTHONPATH=/tmp/old``) and writes its steps as JSON;
``plot`` draws each file's episode in a panel: the queue's line from the service point (star),
the robot's way (its colour: time), the people of the queue where they stood when the robot
came into line for good (within ``sim.world.IN_LINE`` of the line), and that point.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sim.world import IN_LINE, SCENARIOS

#: The scenarios with a queue, which ``record`` takes.
QUEUE_SCENARIOS = tuple(s for s in SCENARIOS if s not in ("groups", "corridor"))


def record(scenario: str, seed: int, out: Path) -> None:
    import torch

    torch.set_num_threads(1)
    from costmap.model import load_model
    from sim.episode import run_episode

    ep = run_episode(scenario, seed, "ours-perception", load_model(threads=1), record=True)
    assert ep.world is not None and ep.world.queue is not None  # QUEUE_SCENARIOS only
    steps = [{k: v for k, v in s.items() if k != "cost"} for s in ep.steps]
    q = ep.world.queue
    out.write_text(
        json.dumps(
            {
                "scenario": scenario,
                "seed": seed,
                "metrics": ep.metrics.__dict__,
                "line": q.line.tolist(),
                "walls": ep.world.walls.tolist(),
                "steps": steps,
            }
        )
    )


def plot(episodes: list[dict], titles: list[str], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(episodes)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.6), squeeze=False)
    for ax, ep, title in zip(axes[0], episodes, titles):
        line = np.array(ep["line"])
        goal, u = line[0], (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
        robot = np.array([s["robot"][:2] for s in ep["steps"]])
        rel = robot - goal
        off = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        outside = np.flatnonzero(off >= IN_LINE)
        k = int(outside[-1]) + 1 if len(outside) else 0
        k = min(k, len(robot) - 1)
        for w in ep["walls"]:
            ax.plot(*np.array(w).T, color="0.3", lw=2)
        ax.plot(*line.T, "--", color="0.6", lw=1)
        t = np.array([s["t"] for s in ep["steps"]])
        sc = ax.scatter(*robot.T, c=t, s=4, cmap="viridis")
        queue = np.array([p[2:] for p in ep["steps"][k]["people"] if p[1] == "queue"])
        if len(queue):
            ax.plot(*queue.T, "o", color="tab:blue", ms=7, label="queue, then")
        ax.plot(*robot[k], "s", color="tab:red", ms=8, label=f"in line at {t[k]:.1f} s")
        ax.plot(*goal, "*", color="k", ms=14)
        m = ep["metrics"]
        ax.set_title(f"{title}: {'cut in' if m['cut_in'] else 'no cut-in'}", fontsize=10)
        lo = np.minimum(robot.min(0), goal) - 1.0
        hi = np.maximum(robot.max(0), goal) + 1.0
        lo[0] = min(lo[0], goal[0] - 9.0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=8)
        fig.colorbar(sc, ax=ax, shrink=0.7, label="t [s]")
    fig.tight_layout()
    fig.savefig(out, dpi=80)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("scenario", choices=QUEUE_SCENARIOS)
    r.add_argument("seed", type=int)
    r.add_argument("out", type=Path)
    p = sub.add_parser("plot")
    p.add_argument("files", type=Path, nargs="+")
    p.add_argument("--titles", default=None, help="one per file, separated by |")
    p.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if a.cmd == "record":
        if not a.out.parent.is_dir():
            ap.error(f"{a.out.parent} is not a folder")
        record(a.scenario, a.seed, a.out)
        return
    titles = a.titles.split("|") if a.titles else [f.stem for f in a.files]
    if len(titles) != len(a.files):
        ap.error(f"--titles names {len(titles)} panels for {len(a.files)} files")
    episodes = []
    for f in a.files:
        try:
            ep = json.loads(f.read_text())
        except (OSError, ValueError) as e:
            ap.error(f"{f}: not an episode written by 'record' ({e})")
        if not isinstance(ep, dict) or not {"line", "walls", "steps", "metrics"} <= set(ep):
            ap.error(f"{f}: not an episode written by 'record' (no line, walls, steps, metrics)")
        episodes.append(ep)
    plot(episodes, titles, a.out)


if __name__ == "__main__":
    main()
