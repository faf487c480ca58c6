"""Benchmark data-parallel training on this CPU: 1 process × 2 threads against 2 processes ×
1 thread (torchrun, gloo over loopback), for the same steps of the default configuration.

    .venv/bin/python scripts/bench_train_ddp.py [--steps 150] [--batch-size 64] [--views 4]

Each process trains on its own batch of ``--batch-size`` samples per step, so 2 processes train
on twice the samples per step. The rates leave out the first ``--skip`` steps (starting the
data workers, the first batch) and the final writes; nothing is evaluated. Prints one table.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _worker(args: argparse.Namespace) -> None:
    """One training process (under torchrun when there are several)."""
    import torch

    from costmap.train import TrainConfig, train

    torch.set_num_threads(args.threads)
    cfg = TrainConfig(
        samples=args.steps * args.batch_size,
        epochs=1,
        batch_size=args.batch_size,
        views=args.views,
        workers=args.workers,
        checkpoint_every=10**9,
    )
    stamps: list[float] = []

    def clock() -> float:  # train() reads it once at the start and once per step
        stamps.append(time.perf_counter())
        return stamps[-1]

    out = Path(args.result).with_suffix(".safetensors")
    train(cfg, out, progress=False, device="cpu", clock=clock)
    if int(os.environ.get("RANK", "0")) == 0:
        Path(args.result).write_text(json.dumps({"stamps": stamps}))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _run(args: argparse.Namespace, procs: int, threads: int, tmp: Path) -> dict[str, float]:
    result = tmp / f"{procs}x{threads}.json"
    common = [
        *("--steps", str(args.steps), "--batch-size", str(args.batch_size)),
        *("--views", str(args.views), "--workers", str(args.workers)),
        *("--threads", str(threads), "--worker", "--result", str(result)),
    ]
    if procs == 1:
        cmd = [sys.executable, __file__, *common]
    else:
        cmd = [
            *(sys.executable, "-m", "torch.distributed.run", "--nnodes", "1"),
            *("--nproc-per-node", str(procs), "--master-addr", "127.0.0.1"),
            *("--master-port", str(_free_port()), __file__, *common),
        ]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "GLOO_SOCKET_IFNAME": "lo"}
    subprocess.run(cmd, env=env, check=True)
    stamps = json.loads(result.read_text())["stamps"][1:]  # the ends of the steps
    skip = min(args.skip, len(stamps) - 2)
    steps = len(stamps) - 1 - skip
    rate = steps / (stamps[-1] - stamps[skip])
    return {"steps_s": rate, "samples_s": rate * args.batch_size * procs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--batch-size", type=int, default=64, help="per process")
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--workers", type=int, default=1, help="data workers per process")
    ap.add_argument("--skip", type=int, default=10, help="first steps left out of the rates")
    ap.add_argument("--threads", type=int, default=2, help=argparse.SUPPRESS)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    if args.worker:
        _worker(args)
        return
    if args.steps < 3:
        ap.error("--steps must be at least 3")

    import torch

    print(
        f"torch {torch.__version__}, {os.cpu_count()} CPUs; {args.steps} steps of batch "
        f"{args.batch_size} per process, views {args.views}, {args.workers} data worker(s) "
        f"per process; rates without the first {min(args.skip, args.steps - 2)} steps"
    )
    print(f"{'':26s} {'steps/s':>8s} {'samples/s':>10s}")
    with tempfile.TemporaryDirectory() as tmp:
        for procs, threads in ((1, 2), (2, 1)):
            r = _run(args, procs, threads, Path(tmp))
            name = f"{procs} process{'es' if procs > 1 else ''} × {threads} thread"
            name += "s" if threads > 1 else ""
            print(f"{name:26s} {r['steps_s']:8.3f} {r['samples_s']:10.1f}")


if __name__ == "__main__":
    main()
