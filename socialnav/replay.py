"""``socialnav replay``: one or several recordings, optionally in parallel processes."""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from bags.errors import BagError

__all__ = ["FULL_EVERY", "ReplayJob", "format_summary", "make_detector", "run_replays"]


#: The detector runs at the full image size every this many frames, at the fast size between
#: (scripts/bench_replay.py: 15.6 instead of 8.7 frames/s, the queue joined on 97.9 % of frames;
#: scripts/bench_tracking.py: 0 id switches, 0 frames lost, as at full size on every frame; with
#: 6 the farthest queued person is never confirmed).
FULL_EVERY = 4


@dataclass(frozen=True)
class ReplayJob:
    """The command line's options (picklable, for worker processes)."""

    out: Path
    profile: str = "auto"
    topics: dict[str, str] = field(default_factory=dict)
    calib: str | None = None
    goal_xy: tuple[float, float] | None = None
    world_frame: str = "odom"
    every: int = 1
    rerun: Path | None = None
    force: bool = False
    backend: str = "auto"
    imgsz: int = 640
    conf: float = 0.25
    fast_imgsz: int = 320
    full_every: int = FULL_EVERY
    model: str | None = None
    pair_tolerance_ms: float | None = None


def make_detector(
    backend: str = "auto",
    imgsz: int = 640,
    conf: float = 0.25,
    fast_imgsz: int = 320,
    full_every: int = FULL_EVERY,
) -> Any:
    """The person detector for ``backend`` (``auto``: the fastest one installed); with
    ``full_every`` > 1 it runs ``imgsz`` every ``full_every`` frames and ``fast_imgsz`` between."""
    from perception.backends import make_backend

    return make_backend(
        backend, imgsz=imgsz, conf=conf, fast_imgsz=fast_imgsz, full_every=full_every
    )


def _rrd_path(rerun: Path, bag: Path, several: bool) -> Path:
    """``FILE.rrd`` for one recording; ``FILE-<name>.rrd`` each with several; a folder: inside."""
    if rerun.suffix != ".rrd":
        return rerun / f"{bag.name}.rrd"
    return rerun.with_name(f"{rerun.stem}-{bag.name}.rrd") if several else rerun


def _one(
    bag: Path, out: Path, job: ReplayJob, progress: bool, quiet: bool, several: bool = False
) -> dict[str, Any]:
    from costmap.model import load_model
    from socialnav.pipeline import ReplayConfig, ReplayError, replay_recording

    cfg = ReplayConfig(
        profile=job.profile,
        topics=dict(job.topics),
        calib=job.calib,
        goal_xy=job.goal_xy,
        world_frame=job.world_frame,
        every=job.every,
    )
    if job.pair_tolerance_ms is not None:
        ns = round(job.pair_tolerance_ms * 1e6)
        cfg = replace(cfg, sync=replace(cfg.sync, pair_tolerance_ns=ns))
    sink = None
    rrd = None
    try:
        detector = make_detector(job.backend, job.imgsz, job.conf, job.fast_imgsz, job.full_every)
        model = load_model(job.model)
        if job.rerun is not None:
            from socialnav.viz import RerunSink

            rrd = _rrd_path(job.rerun, bag, several)
            sink = RerunSink(rrd, bag.name)
        summary = replay_recording(
            [bag],
            out,
            detector,
            model,
            cfg,
            force=job.force,
            progress=progress,
            quiet=quiet,
            sink=sink,
        )
    except (BagError, ReplayError, ValueError, OSError) as err:
        return {"recording": [str(bag)], "error": str(err)}
    finally:
        if sink is not None:
            sink.close()
    summary["output"] = str(out)
    if rrd is not None:
        summary["rerun"] = str(rrd)
    return summary


def format_summary(s: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    name = Path(s["recording"][0]).name
    if "error" in s:
        return f"{name}: error: {s['error']}"
    f, sec = s["frames"], s["seconds"]
    busiest = ", ".join(f"{k} {v * 1000 / max(f['processed'], 1):.1f}" for k, v in sec.items())
    lines = [
        f"{name}: {f['processed']} of {f['read']} frames processed at {s['fps']} fps, "
        f"{f['costmaps']} cost maps, {s['tracks']} people tracked, "
        f"{s['memories_cleared_by_lidar']} memories cleared by the lidar",
        f"  per frame [ms]: {busiest}",
        f"  output: {s['output']}",
    ]
    if s.get("skipped"):
        lines.append("  skipped: " + "; ".join(f"{k}: {v}" for k, v in s["skipped"].items()))
    if s.get("rerun"):
        lines.append(f"  rerun: {s['rerun']} (open with: rerun {s['rerun']})")
    return "\n".join(lines)


def run_replays(bags: list[Path], job: ReplayJob, jobs: int = 1) -> list[dict[str, Any]]:
    """Replay each recording into ``job.out`` (one) or ``job.out/<name>/`` (several)."""
    names = [b.name for b in bags]
    if len(set(names)) != len(names):
        msg = "two recordings have the same name; replay them into different --out folders"
        raise ValueError(msg)
    outs = [job.out] if len(bags) == 1 else [job.out / b.name for b in bags]
    if len(bags) > 1:
        job.out.mkdir(parents=True, exist_ok=True)
    if jobs > 1 and len(bags) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_one, b, o, job, False, True, True) for b, o in zip(bags, outs)]
            summaries = [f.result() for f in futures]
    else:
        summaries = [_one(b, o, job, True, False, len(bags) > 1) for b, o in zip(bags, outs)]
    for s in summaries:
        print(format_summary(s))
    if len(bags) > 1:
        (job.out / "summary.json").write_text(json.dumps(summaries, indent=2) + "\n")
    failed = [s for s in summaries if "error" in s]
    if failed:
        print(f"socialnav: error: {len(failed)} of {len(bags)} recordings failed", file=sys.stderr)
    return summaries
