"""``socialnav replay``: one or several recordings, optionally in parallel processes."""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bags.errors import BagError
from socialnav.config import FULL_EVERY, Config

__all__ = ["format_summary", "make_detector", "run_replays"]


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


@dataclass(frozen=True)
class _Job:
    """One recording's replay (picklable, for worker processes)."""

    bag: Path
    out: Path
    cfg: Config
    force: bool
    rerun: str | None  # a file or folder, or a viewer's address
    several: bool


def _one(job: _Job, progress: bool, quiet: bool) -> dict[str, Any]:
    from costmap.model import load_model
    from socialnav.pipeline import ReplayError, replay_recording

    cfg, bag = job.cfg, job.bag
    sink = None
    rrd = None
    try:
        detector = make_detector(cfg.detector, cfg.imgsz, cfg.conf, cfg.fast_imgsz, cfg.full_every)
        model = load_model(cfg.model)
        if job.rerun is not None:
            from socialnav.viz import RerunSink

            if "://" in job.rerun:
                sink = RerunSink(None, bag.name, url=job.rerun)
            else:
                rrd = _rrd_path(Path(job.rerun), bag, job.several)
                sink = RerunSink(rrd, bag.name)
        summary = replay_recording(
            [bag],
            job.out,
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
    summary["output"] = str(job.out)
    if rrd is not None:
        summary["rerun"] = str(rrd)
    elif job.rerun is not None:
        summary["rerun"] = job.rerun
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


def run_replays(
    bags: list[Path], out: Path, cfg: Config = Config(), *, force: bool = False, jobs: int = 1
) -> list[dict[str, Any]]:
    """Replay each recording into ``out`` (one) or ``out/<name>/`` (several), with the rerun
    recording ``cfg.rerun`` names (a file, a folder, or a viewer's address)."""
    names = [b.name for b in bags]
    if len(set(names)) != len(names):
        msg = "two recordings have the same name; replay them into different --out folders"
        raise ValueError(msg)
    several = len(bags) > 1
    outs = [out] if not several else [out / b.name for b in bags]
    if several:
        out.mkdir(parents=True, exist_ok=True)
    work = [_Job(b, o, cfg, force, cfg.rerun, several) for b, o in zip(bags, outs)]
    if jobs > 1 and several:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            summaries = list(pool.map(_one, work, [False] * len(work), [True] * len(work)))
    else:
        summaries = [_one(j, True, False) for j in work]
    for s in summaries:
        print(format_summary(s))
    if several:
        (out / "summary.json").write_text(json.dumps(summaries, indent=2) + "\n")
    failed = [s for s in summaries if "error" in s]
    if failed:
        print(f"socialnav: error: {len(failed)} of {len(bags)} recordings failed", file=sys.stderr)
    return summaries
