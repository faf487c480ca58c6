"""Many episodes, the same seeds under every condition, in worker processes; the table of norms.

Episode i of a set runs scenario ``scenarios[i % len(scenarios)]`` with seed ``seed + i``, so a
set is reproducible from its arguments and a condition's row compares with another's episode
for episode. Workers take one thread each (``socialnav.runtime.ThreadPolicy``'s one-per-process
share) and load the social cost model once.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from sim.episode import CONDITIONS, run_episode
from sim.world import SCENARIOS

__all__ = ["episode_plan", "run_set", "run_tasks", "summarise", "table", "write_set"]

_MODEL: Any = None


def episode_plan(
    episodes: int, scenarios: Sequence[str] = SCENARIOS, seed: int = 0
) -> list[tuple[str, int]]:
    """(scenario, seed) of each episode of a set."""
    return [(scenarios[i % len(scenarios)], seed + i) for i in range(episodes)]


def _init(weights: str | None) -> None:
    global _MODEL
    import torch

    torch.set_num_threads(1)
    from costmap.model import load_model

    _MODEL = load_model(weights, threads=1)


def _run(task: tuple[str, int, str]) -> dict[str, Any]:
    scenario, seed, condition = task
    model = _MODEL if condition.startswith("ours") else None
    return asdict(run_episode(scenario, seed, condition, model).metrics)


def run_set(
    episodes: int,
    *,
    scenarios: Sequence[str] = SCENARIOS,
    conditions: Sequence[str] = CONDITIONS,
    seed: int = 0,
    jobs: int | None = None,
    weights: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run every episode of the set under every condition; rows in (condition, episode) order.

    Raises:
        ValueError: an unknown scenario or condition.
    """
    for c in conditions:
        if c not in CONDITIONS:
            msg = f"unknown condition {c!r}; choose from {', '.join(CONDITIONS)}"
            raise ValueError(msg)
    for s in scenarios:
        if s not in SCENARIOS:
            msg = f"unknown scenario {s!r}; choose from {', '.join(SCENARIOS)}"
            raise ValueError(msg)
    plan = episode_plan(episodes, scenarios, seed)
    tasks = [(s, k, c) for c in conditions for s, k in plan]
    rows = run_tasks(tasks, _run, _init, (weights,), jobs=jobs, progress=progress)
    order = {t: i for i, t in enumerate(tasks)}
    rows.sort(key=lambda r: order[(r["scenario"], r["seed"], r["condition"])])
    return rows


def run_tasks(
    tasks: Sequence[Any],
    run: Callable[[Any], dict[str, Any]],
    init: Callable[..., None],
    initargs: tuple[Any, ...],
    *,
    jobs: int | None = None,
    progress: bool = True,
    desc: str = "episodes",
) -> list[dict[str, Any]]:
    """``run`` on every task, in ``jobs`` spawned processes set up by ``init`` (this process
    alone for one job), behind a progress bar; rows in the order they finish."""
    from tqdm import tqdm

    jobs = jobs or len(os.sched_getaffinity(0))
    bar = tqdm(total=len(tasks), desc=desc, unit="ep", disable=not progress)
    rows: list[dict[str, Any]] = []
    if jobs == 1:
        init(*initargs)
        for t in tasks:
            rows.append(run(t))
            bar.update()
    else:
        ctx = mp.get_context("spawn")  # a fresh interpreter: no threads inherited mid-state
        with ctx.Pool(jobs, initializer=init, initargs=initargs) as pool:
            for row in pool.imap_unordered(run, tasks, chunksize=1):
                rows.append(row)
                bar.update()
    bar.close()
    return rows


def summarise(rows: Sequence[dict[str, Any]], by: str = "condition") -> dict[str, dict[str, Any]]:
    """Per condition (or ``by`` another field): episodes, success, cut-ins, group intrusions,
    collisions, closest approach, time near people, time to goal."""
    out: dict[str, dict[str, Any]] = {}
    for key in dict.fromkeys(r[by] for r in rows):
        rs = [r for r in rows if r[by] == key]
        n = len(rs)
        times = [r["time_to_goal"] for r in rs if r["success"]]
        out[key] = {
            "episodes": n,
            "success %": round(100 * sum(r["success"] for r in rs) / n, 2),
            "cut-in %": round(100 * sum(r["cut_in"] for r in rs) / n, 2),
            "group intrusion %": round(100 * sum(r["group_intrusion"] for r in rs) / n, 2),
            "cut-in or intrusion %": round(
                100 * sum(r["cut_in"] or r["group_intrusion"] for r in rs) / n, 2
            ),
            "collisions": sum(r["collisions"] for r in rs),
            "episodes with a collision": sum(r["collisions"] > 0 for r in rs),
            "closest approach min / median [m]": [
                round(float(np.min([r["closest"] for r in rs])), 2),
                round(float(np.median([r["closest"] for r in rs])), 2),
            ],
            "within 0.45 m, mean [s]": round(float(np.mean([r["near_time"] for r in rs])), 2),
            "time to goal, median [s]": round(float(np.median(times)), 1) if times else None,
        }
    return out


def table(summary: dict[str, dict[str, Any]], first: str = "condition") -> str:
    """A Markdown table of ``summarise``'s result."""
    cols = list(next(iter(summary.values())).keys()) if summary else []
    head = f"| {first} | " + " | ".join(cols) + " |"
    rule = "|" + "---|" * (len(cols) + 1)
    body = [
        f"| {k} | "
        + " | ".join(
            " / ".join(map(str, v)) if isinstance(v, list) else ("–" if v is None else str(v))
            for v in row.values()
        )
        + " |"
        for k, row in summary.items()
    ]
    return "\n".join([head, rule, *body])


def write_set(rows: Sequence[dict[str, Any]], out: Path, meta: dict[str, Any]) -> None:
    """``out/episodes.jsonl`` (one row per episode and condition) and ``out/summary.json``,
    each written whole under a temporary name and renamed."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".episodes.jsonl.partial"
    with tmp.open("w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    tmp.replace(out / "episodes.jsonl")
    summary = {
        **meta,
        "by condition": summarise(rows),
        "by condition and scenario": {
            c: summarise([r for r in rows if r["condition"] == c], by="scenario")
            for c in dict.fromkeys(r["condition"] for r in rows)
        },
        "failures": [
            {k: r[k] for k in ("condition", "scenario", "seed", "why")}
            | {
                "cut_in": r["cut_in"],
                "group_intrusion": r["group_intrusion"],
                "collisions": r["collisions"],
            }
            for r in rows
            if not r["success"] or r["cut_in"] or r["group_intrusion"] or r["collisions"]
        ],
    }
    tmp = out / ".summary.json.partial"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out / "summary.json")
