"""``socialnav replay --ray`` on a local Ray cluster: recordings per minute with 1 and 2 actors.

    .venv/bin/python scripts/bench_cluster.py [--recordings 4] [--seconds 12]

Writes the sample recording (``--seconds`` long) once and copies it ``--recordings`` times into a
folder, starts ``ray start --head`` with 2 CPUs on loopback in a private network namespace, then
replays the folder with ``--ray --jobs 1`` (one actor of one CPU, one torch thread) and
``--jobs 2`` (two actors, one thread each), and for comparison locally (``--jobs 1``: one
process, 2 threads). Reports wall time and recordings per minute for each; every run starts
from an empty ``--out`` and includes the actors' start (detector and model loading).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.middleware import in_network_of, in_private_network  # noqa: E402 - repo root first

BIN = Path(sys.executable).parent
PORT = 6392


def _wait_for_head(head: subprocess.Popen, env: dict[str, str]) -> None:
    probe = in_network_of(head.pid, [str(BIN / "ray"), "status", f"--address=127.0.0.1:{PORT}"])
    deadline = time.monotonic() + 120
    while subprocess.run(probe, capture_output=True, env=env).returncode != 0:
        if head.poll() is not None or time.monotonic() > deadline:
            raise SystemExit("ray start --head failed")
        time.sleep(1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--recordings", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=12.0, help="length of each recording")
    args = ap.parse_args()

    from bags.sample import write_sample
    from socialnav.sample import person_sprites

    work = Path(tempfile.mkdtemp(prefix="/tmp/sn-bench-"))
    # loopback inside a private network namespace: no token authentication to set up
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
    head = None
    try:
        one = write_sample(work / "one", person_sprites(), duration=args.seconds, progress=False)
        recs = work / "recs"
        for i in range(args.recordings):
            shutil.copytree(one, recs / f"rec{i}")
        cmd = [
            str(BIN / "ray"),
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={PORT}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={work / 'ray'}",
        ]
        head = subprocess.Popen(
            in_private_network(cmd),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        _wait_for_head(head, env)
        replay = [str(BIN / "socialnav"), "replay", str(recs)]
        runs = {
            "local, 1 process × 2 threads": [*replay, "--jobs", "1"],
            "ray, 1 actor (1 CPU)": [*replay, "--ray", f"127.0.0.1:{PORT}", "--jobs", "1"],
            "ray, 2 actors (1 CPU each)": [*replay, "--ray", f"127.0.0.1:{PORT}", "--jobs", "2"],
        }
        print(f"{args.recordings} recordings of {args.seconds:g} s (the sample, 10 Hz)")
        for name, cmd in runs.items():
            out = work / "out"
            shutil.rmtree(out, ignore_errors=True)
            t0 = time.perf_counter()
            run = subprocess.run(
                in_network_of(head.pid, [*cmd, "--out", str(out)]),
                capture_output=True,
                text=True,
                env=env,
            )
            wall = time.perf_counter() - t0
            if run.returncode != 0:
                print(f"{name}: failed ({run.returncode}): {run.stderr[-500:]}")
                continue
            print(f"{name:32s} {wall:7.1f} s   {60 * args.recordings / wall:5.2f} recordings/min")
    finally:
        if head is not None:
            os.killpg(head.pid, signal.SIGTERM)
            head.wait(60)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
