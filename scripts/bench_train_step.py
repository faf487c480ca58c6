"""Benchmark a training step on this CPU: the network's step alone (float32 / bfloat16
autocast, contiguous / channels-last) and the whole loop with its data worker (threads,
precision), on the training mixture.

    .venv/bin/python scripts/bench_train_step.py [--steps 300] [--mixture limits] [--views 4]

The loop's rate leaves out the first 50 steps (starting the data worker) and the writes;
nothing is evaluated. The generator's time per batch (one process) is printed as well. Run it
on an otherwise idle machine: the rates are what a training run gets.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from costmap.grid import INPUT_CHANNELS
from costmap.nets import build
from costmap.train import TrainConfig, make_batch, train


def _step_ms(precision: str, channels_last: bool, threads: int, batch: int) -> float:
    """Median forward + backward + Adam step of ``sunet`` on random data [ms]."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = build("sunet")
    x = torch.rand(batch, INPUT_CHANNELS, 120, 120)
    y = (torch.rand(batch, 1, 120, 120) > 0.9).float()
    if channels_last:
        net = net.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    times = []
    for _ in range(18):
        t = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            out = net(x)
        loss = F.binary_cross_entropy_with_logits(out.float(), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    return 1000.0 * float(np.median(times[3:]))


def _loop_rate(cfg: TrainConfig, threads: int, steps: int) -> float:
    """Steps per second of ``costmap.train.train`` after its first 50 steps."""
    torch.set_num_threads(threads)
    stamps: list[float] = []

    def clock() -> float:  # train() reads the clock once per step
        stamps.append(time.perf_counter())
        return stamps[-1]

    with tempfile.TemporaryDirectory() as tmp:
        train(cfg, Path(tmp) / "w.safetensors", progress=False, stop_after=steps, clock=clock)
    return (len(stamps) - 51) / (stamps[-1] - stamps[50])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--mixture", default="limits")
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--batch-size", type=int, default=64)
    a = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    print(f"torch {torch.__version__}; batch {a.batch_size}, mixture {a.mixture}, {a.views} views")
    for threads in (1, 2):
        for precision in ("fp32", "bf16"):
            for cl in (False, True):
                ms = _step_ms(precision, cl, threads, a.batch_size)
                layout = "channels-last" if cl else "contiguous"
                print(f"network step  {threads} thread(s)  {precision}  {layout:13s} {ms:6.0f} ms")
    t = time.perf_counter()
    for i in range(20):
        make_batch(0, i, a.batch_size, a.views, mixture=a.mixture)
    gen_ms = (time.perf_counter() - t) * 50
    print(f"generator (1 process)                          {gen_ms:6.0f} ms/batch")
    for threads, precision in ((2, "fp32"), (2, "bf16"), (1, "fp32"), (1, "bf16")):
        cfg = TrainConfig(
            samples=a.batch_size * (a.steps + 1),
            epochs=1,
            batch_size=a.batch_size,
            views=a.views,
            mixture=a.mixture,
            precision=precision,
            checkpoint_every=10**9,
        )
        rate = _loop_rate(cfg, threads, a.steps)
        print(
            f"training loop {threads} thread(s)  {precision}  + 1 data worker   {rate:6.2f} steps/s"
        )


if __name__ == "__main__":
    main()
