"""Benchmark the social cost function on this CPU: inference latency and throughput, planning,
scene generation. Prints one table; numbers are medians.

    .venv/bin/python scripts/bench_costmap.py [--model PATH] [--paper-model PATH] [--threads 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from costmap.evaluate import plan_scene
from costmap.generators import training_scene
from costmap.grid import rasterize
from costmap.io import load_test_set
from costmap.model import CostModel, load_model
from costmap.nets import build
from costmap.scenes import label


def _median_ms(fn, n: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e3)


def _bench_model(name: str, model: CostModel, grids: np.ndarray, scenes: list) -> None:
    one = grids[:1]
    lat = _median_ms(lambda: model.predict_grids(one), 200)
    i = iter(range(10**9))

    def scene() -> np.ndarray:
        s = scenes[next(i) % len(scenes)]
        return model.predict(s.people, s.goal)

    with_grid = _median_ms(scene, 200)
    batch = grids[:32]
    per_batch = _median_ms(lambda: model.predict_grids(batch, batch_size=32), 20, warmup=3)
    print(
        f"{name:28s} batch 1 ({model.runtime}): {lat:6.2f} ms/map, {with_grid:6.2f} with "
        f"rasterisation   batch 32 (torch): {32e3 / per_batch:7.0f} maps/s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", help="weights (default: the shipped model)")
    ap.add_argument("--paper-model", help="trained paper-architecture weights (else untrained)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")

    scenes = load_test_set("mixed", n=64)
    grids = np.stack([rasterize(s.people, s.goal) for s in scenes])
    r = iter(range(10**9))

    def one_grid() -> np.ndarray:
        s = scenes[next(r) % len(scenes)]
        return rasterize(s.people, s.goal)

    ms = _median_ms(one_grid, 300)
    people = np.mean([len(s.people) for s in scenes])
    print(f"{'rasterisation':28s} {ms:6.2f} ms/scene ({people:.1f} people on average)")
    _bench_model("ours (sunet)", load_model(args.model), grids, scenes)
    _bench_model("ours (sunet), torch only", load_model(args.model, runtime="torch"), grids, scenes)
    paper = load_model(args.paper_model) if args.paper_model else CostModel(build("paper"), "paper")
    _bench_model("paper architecture", paper, grids, scenes)

    cost = np.zeros((120, 120), dtype=np.float32)
    i = iter(range(10**9))
    ms = _median_ms(lambda: plan_scene(cost, scenes[next(i) % len(scenes)]), 100, warmup=5)
    print(f"{'planner (csgraph Dijkstra)':28s} {ms:6.2f} ms/plan")

    rng = np.random.default_rng(0)
    ms = _median_ms(lambda: label(training_scene(rng)), 300, warmup=10)
    print(f"{'training scene + label':28s} {ms:6.2f} ms/sample ({1e3 / ms:.0f} samples/s, 1 core)")


if __name__ == "__main__":
    main()
