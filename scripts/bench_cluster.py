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
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.middleware import RAY_ENV, in_network_of, ray_head  # noqa: E402 - repo root first

BIN = Path(sys.executable).parent
PORT = 6392


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--recordings", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=12.0, help="length of each recording")
    args = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class

    from sampleworld.sprites import person_sprites
    from sampleworld.world import write_sample

    work = Path(tempfile.mkdtemp(prefix="/tmp/sn-bench-"))
    env = RAY_ENV
    try:
        one = write_sample(work / "one", person_sprites(), duration=args.seconds, progress=False)
        recs = work / "recs"
        for i in range(args.recordings):
            shutil.copytree(one, recs / f"rec{i}")
        (work / "ray").mkdir()
        with ray_head(PORT, work / "ray") as head:
            _runs(head, recs, work, env, args)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _runs(
    head: subprocess.Popen, recs: Path, work: Path, env: dict[str, str], args: argparse.Namespace
) -> None:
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


if __name__ == "__main__":
    main()
