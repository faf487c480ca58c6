"""``socialnav replay``: recordings and folders of recordings, in processes or on a Ray cluster.

Each PATH is a recording (a ROS 1 ``.bag`` file, a ROS 2 bag folder, a ROS 1 recording split by
``rosbag record --split`` into ``NAME_0.bag, NAME_1.bag, …``) or a folder searched recursively
for recordings. Outputs mirror the input tree under ``--out``: one recording given alone writes
into ``--out`` itself; a folder's recordings go to ``OUT/<path inside the folder>/``; with several
PATHs each goes under its own name. A recording whose outputs are complete (its ``summary.json``
is there; outputs are published atomically) and were made from the same input files,
configuration and weights (``socialnav.replay.provenance``) is skipped on a re-run unless ``force``;
one made otherwise is replayed again and the table says why; a ``summary.json`` socialnav did
not write stops the run before any work. One that fails, or whose worker process dies, does not
stop the others; at the end a table on the terminal and ``OUT/index.json`` list every recording
with its status.
"""

from __future__ import annotations

import json
import multiprocessing
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from bags.errors import BagError
from socialnav.config import Config
from socialnav.replay.provenance import change, provenance, read_summary

__all__ = [
    "Found",
    "Job",
    "LocalRunner",
    "ReplayWorker",
    "failure",
    "find_recordings",
    "format_summary",
    "format_table",
    "rrd_path",
    "run_replays",
]

_SPLIT = re.compile(r"^(?P<stem>.+)_(?P<index>\d+)\.bag$")
_ROS2_FILES = ("*.mcap", "*.db3")


# --------------------------------------------------------------------------- finding recordings


@dataclass(frozen=True)
class Found:
    """One recording to replay.

    Attributes:
        parts: the files or folder it is made of (several for a split ROS 1 recording).
        rel: its output folder relative to ``--out`` (``.``: ``--out`` itself).
    """

    parts: tuple[Path, ...]
    rel: Path

    @property
    def name(self) -> str:
        """How the tables name it: its path inside the searched folder, or its own name."""
        return self.parts[0].name if self.rel == Path(".") else self.rel.as_posix()


def _is_ros2_folder(path: Path) -> bool:
    """A ROS 2 bag folder: its metadata, or (cut short before rosbag2 wrote it) storage files."""
    return (path / "metadata.yaml").is_file() or any(
        f.is_file() for pattern in _ROS2_FILES for f in path.glob(pattern)
    )


def _bag_files(files: list[Path]) -> list[tuple[str, tuple[Path, ...]]]:
    """ROS 1 recordings among ``files`` of one folder: (name, parts); ``NAME_0.bag``,
    ``NAME_1.bag``, … with consecutive indices from 0 are one recording named ``NAME``."""
    split: dict[str, dict[int, Path]] = {}
    for f in files:
        m = _SPLIT.match(f.name)
        if m:
            split.setdefault(m["stem"], {})[int(m["index"])] = f
    grouped = {
        stem: parts
        for stem, parts in split.items()
        if len(parts) > 1 and sorted(parts) == list(range(len(parts)))
    }
    taken = {p for parts in grouped.values() for p in parts.values()}
    out: list[tuple[str, tuple[Path, ...]]] = [(f.name, (f,)) for f in files if f not in taken]
    out += [(stem, tuple(parts[i] for i in sorted(parts))) for stem, parts in grouped.items()]
    return sorted(out)


def _search(folder: Path, rel: Path, exclude: Path | None) -> Iterator[Found]:
    entries = sorted(folder.iterdir())
    bags = [e for e in entries if e.is_file() and e.suffix == ".bag"]
    for name, parts in _bag_files(bags):
        yield Found(parts, rel / name)
    for sub in entries:
        if not sub.is_dir() or sub.name.startswith("."):
            continue
        if exclude is not None and sub.resolve() == exclude:
            continue
        if _is_ros2_folder(sub):
            yield Found((sub,), rel / sub.name)
        else:
            yield from _search(sub, rel / sub.name, exclude)


def find_recordings(paths: Sequence[Path], exclude: Path | None = None) -> list[Found]:
    """The recordings named or found under ``paths``, each with its output folder.

    Args:
        paths: recordings or folders to search.
        exclude: a folder not to search (the output folder, when it lies inside an input one).

    Raises:
        ValueError: a path that does not exist, is no recording, holds none, or two recordings
            that would write the same output folder.
    """
    exclude = exclude.resolve() if exclude is not None else None
    several = len(paths) > 1
    found: list[Found] = []
    for p in paths:
        p = Path(p)
        if not p.exists():
            msg = f"recording not found: {p}"
            raise ValueError(msg)
        if p.is_file():
            if p.suffix != ".bag":
                msg = f"{p} is neither a ROS 1 .bag file nor a ROS 2 bag folder"
                raise ValueError(msg)
            found.append(Found((p,), Path(p.name) if several else Path(".")))
        elif _is_ros2_folder(p):
            found.append(Found((p,), Path(p.name) if several else Path(".")))
        else:
            inside = list(_search(p, Path(p.name) if several else Path(), exclude))
            if not inside:
                msg = (
                    f"{p} is neither a ROS 1 .bag file nor a ROS 2 bag folder, and holds none "
                    "(searched for .bag files and folders with metadata.yaml, .mcap or .db3)"
                )
                raise ValueError(msg)
            found.extend(inside)
    seen: dict[Path, Found] = {}
    for f in found:
        if f.rel in seen:
            a, b = seen[f.rel].parts[0], f.parts[0]
            msg = f"{a} and {b} would both write {f.rel}; replay them into different --out folders"
            raise ValueError(msg)
        seen[f.rel] = f
    return found


# --------------------------------------------------------------------------- one recording


def rrd_path(rerun: Path, found: Found, several: bool) -> Path:
    """``FILE.rrd`` for one recording; ``FILE-<name>.rrd`` each with several; a folder: inside
    it, ``<name>.rrd`` mirroring the recordings' output folders."""
    if rerun.suffix != ".rrd":
        return rerun / f"{found.name}.rrd"
    return rerun.with_name(f"{rerun.stem}-{found.name.replace('/', '-')}.rrd") if several else rerun


@dataclass(frozen=True)
class Job:
    """One recording's replay (picklable, for worker processes and Ray actors)."""

    found: Found
    out: Path
    force: bool
    several: bool


@dataclass
class ReplayWorker:
    """Replays recordings with one detector and one model, loaded on first use and kept: one per
    process, or one per Ray actor."""

    cfg: Config
    progress: bool = False
    quiet: bool = True
    cpus: int | None = None  # the CPUs it may use (socialnav.runtime.thread_policy)
    _loaded: tuple[Any, Any] | None = field(default=None, repr=False)

    def _load(self) -> tuple[Any, Any]:
        if self._loaded is None:
            from socialnav.runtime import load_runtime

            rt = load_runtime(self.cfg, cpus=self.cpus)
            self._loaded = (rt.detector, rt.model)
        return self._loaded

    def replay(self, job: Job) -> dict[str, Any]:
        """The recording's summary, with ``output`` (and ``rerun``); ``error`` when it failed."""
        from socialnav.pipeline import ReplayError
        from socialnav.replay.recording import replay_recording
        from socialnav.runtime import rerun_sink

        cfg, found = self.cfg, job.found
        sink = None
        rrd = None
        try:
            detector, model = self._load()
            if cfg.rerun is not None and not cfg.rerun_viewer:
                rrd = rrd_path(Path(cfg.rerun), found, job.several)
                rrd.parent.mkdir(parents=True, exist_ok=True)
            sink = rerun_sink(cfg, found.name, rrd)
            job.out.parent.mkdir(parents=True, exist_ok=True)
            summary = replay_recording(
                list(found.parts),
                job.out,
                detector,
                model,
                cfg,
                force=job.force,
                progress=self.progress,
                quiet=self.quiet,
                sink=sink,
            )
        except (BagError, ReplayError, ValueError, OSError) as err:
            return failure(found, str(err))
        finally:
            if sink is not None:
                sink.close()
        summary["output"] = str(job.out)
        if rrd is not None:
            summary["rerun"] = str(rrd)
        elif cfg.rerun is not None:
            summary["rerun"] = cfg.rerun
        return summary


def failure(found: Found, error: str) -> dict[str, Any]:
    """The summary of a recording that could not be replayed: its parts and the error."""
    return {"recording": [str(p) for p in found.parts], "error": error}


def _serve(conn: Any, cfg: Config, cpus: int) -> None:
    """A worker process: replays the jobs it is sent until it is sent None."""
    worker = ReplayWorker(cfg, cpus=cpus)
    while (job := conn.recv()) is not None:
        conn.send(worker.replay(job))


def _death(code: int | None) -> str:
    """Why a worker process ended, in words."""
    import signal

    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the worker process died ({name}) while replaying it"
    return f"the worker process died (exit status {code}) while replaying it"


# --------------------------------------------------------------------------- the table


def _row(found: Found, out: Path, summary: dict[str, Any], status: str) -> dict[str, Any]:
    row: dict[str, Any] = {
        "recording": found.name,
        "parts": [str(p) for p in found.parts],
        "output": str(out),
        "status": status,
    }
    if "error" in summary:
        row["error"] = summary["error"]
        return row
    row.update(
        duration_s=summary.get("duration_s"),
        frames=summary["frames"]["processed"],
        frames_read=summary["frames"]["read"],
        people=summary["tracks"],
        fps=summary["fps"],
    )
    if summary.get("recovered"):
        row["recovered"] = summary["recovered"]
    for k in ("rerun", "written_by"):
        if summary.get(k):
            row[k] = summary[k]
    return row


def _status(summary: dict[str, Any]) -> str:
    if "error" in summary:
        return "failed"
    return "recovered" if summary.get("recovered") else "ok"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Recording, duration, frames processed, people tracked, fps, status (or error)."""
    head = ["recording", "duration s", "frames", "people", "fps", "status"]
    lines = [head]
    for r in rows:
        dur = r.get("duration_s")
        status = r["status"]
        if "redone" in r:
            status = f"{status} (redone: {r['redone']})"
        if "error" in r:
            status = f"failed: {r['error']}"
        elif "recovered" in r:
            rec = r["recovered"]
            if isinstance(rec, dict) and rec.get("reason"):
                status = f"recovered ({rec['reason']})"
        lines.append(
            [
                r["recording"],
                "-" if dur is None else f"{dur:.1f}",
                str(r.get("frames", "-")),
                str(r.get("people", "-")),
                "-" if r.get("fps") is None else f"{r['fps']:.1f}",
                status,
            ]
        )
    widths = [max(len(x[i]) for x in lines) for i in range(len(head) - 1)]
    text = [
        "  ".join(
            [c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(x, widths))]
            + [x[-1]]
        )
        for x in lines
    ]
    text.insert(1, "-" * max(len(t) for t in text[:1]))
    return "\n".join(text)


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
    if s.get("recovered"):
        lines.append(f"  recovered: {s['recovered']}")
    if s.get("rerun"):
        lines.append(f"  rerun: {s['rerun']} (open with: rerun {s['rerun']})")
    return "\n".join(lines)


# --------------------------------------------------------------------------- many recordings


Runner = Callable[[list[Job], Config], Iterable[tuple[Job, dict[str, Any]]]]


class LocalRunner:
    """Runs the jobs here: in this process (``jobs`` 1), or in ``jobs`` worker processes, each
    with its share of the CPUs and a detector and model loaded once. A worker that dies (a
    crash in a decoder, out of memory, killed from outside) fails the recording it had, and a
    fresh one takes its place for the others.

    Attributes:
        pids: the worker process replaying each recording now (by ``Found.name``).
    """

    def __init__(self, jobs: int = 1) -> None:
        self.jobs = jobs
        self.pids: dict[str, int] = {}

    def __call__(self, work: list[Job], cfg: Config) -> Iterator[tuple[Job, dict[str, Any]]]:
        if self.jobs <= 1 or len(work) <= 1:
            worker = ReplayWorker(cfg, progress=True, quiet=False)
            for j in work:
                yield j, worker.replay(j)
            return
        yield from self._pool(work, cfg)

    def _pool(self, work: list[Job], cfg: Config) -> Iterator[tuple[Job, dict[str, Any]]]:
        from multiprocessing.connection import Connection, wait

        from hw import cpu_info

        # spawned, not forked: a child forked while one of this process's threads (torch's,
        # tqdm's) held a lock can wait for it forever (it did, tracing the network)
        ctx = multiprocessing.get_context("spawn")
        cpus = max(1, cpu_info().cpus // self.jobs)  # the machine's CPUs shared out
        todo = list(reversed(work))
        busy: dict[Connection, tuple[Any, Job]] = {}  # connection → (process, job)

        def start() -> None:
            here, there = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(there, cfg, cpus), daemon=True)
            proc.start()
            there.close()
            give(proc, here)

        def give(proc: Any, conn: Any) -> None:
            if not todo:
                conn.send(None)
                proc.join()
                return
            job = todo.pop()
            conn.send(job)
            busy[conn] = (proc, job)
            self.pids[job.found.name] = proc.pid

        try:
            for _ in range(min(self.jobs, len(work))):
                start()
            while busy:
                for conn in cast(list[Connection], wait(list(busy))):
                    proc, job = busy.pop(conn)
                    self.pids.pop(job.found.name, None)
                    try:
                        summary: dict[str, Any] = conn.recv()
                    except (EOFError, OSError):  # it died: its end of the pipe closed
                        proc.join()
                        yield job, failure(job.found, _death(proc.exitcode))
                        if todo:
                            start()
                        continue
                    yield job, summary
                    give(proc, conn)
        finally:
            for proc, _ in busy.values():
                proc.kill()
                proc.join()


def run_replays(
    paths: Sequence[Path],
    out: Path,
    cfg: Config = Config(),
    *,
    force: bool = False,
    jobs: int = 1,
    runner: Runner | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Replay every recording named or found under ``paths`` into ``out``; one row each.

    Rows (also written to ``out/index.json`` unless a single recording was given) hold the
    recording's name and parts, its output folder, ``status`` (ok, recovered, failed, done
    before) and, but for failures, duration, frames processed, people tracked and fps; failures
    carry ``error``. ``runner`` runs the jobs elsewhere (``socialnav.replay.cluster.ray_runner``).

    Raises:
        ValueError: see ``find_recordings``.
    """
    from tqdm import tqdm

    out = Path(out)
    found = find_recordings(paths, exclude=out)
    several = len(found) > 1 or found[0].rel != Path(".")
    rows: dict[Path, dict[str, Any]] = {}
    work: list[Job] = []
    redo: dict[Path, str] = {}
    for f in found:
        dest = out / f.rel
        done = dest / "summary.json"
        if not force and done.is_file():
            summary = read_summary(done)  # ForeignSummaryError: said before any work
            why = change(summary, provenance(cfg, f.parts))
            if why is None:
                rows[f.rel] = _row(f, dest, summary, "done before")
                continue
            redo[f.rel] = why
        work.append(Job(f, dest, force or f.rel in redo, several))
    if several:
        out.mkdir(parents=True, exist_ok=True)
    total_frames = 0
    bar = tqdm(
        total=len(found),
        initial=len(rows),
        desc="recordings",
        unit="rec",
        disable=not progress or not several,
        position=0,
    )
    run = runner or LocalRunner(jobs)
    for job, summary in run(work, cfg):
        rows[job.found.rel] = _row(job.found, job.out, summary, _status(summary))
        if job.found.rel in redo:
            rows[job.found.rel]["redone"] = redo[job.found.rel]
        if "error" not in summary:
            total_frames += summary["frames"]["processed"]
            if not several:
                if job.found.rel in redo:
                    print(f"{job.found.name}: replayed again: {redo[job.found.rel]}")
                print(format_summary(summary))
        bar.update(1)
        bar.set_postfix(frames=total_frames, failed=sum("error" in r for r in rows.values()))
    bar.close()
    ordered = [rows[f.rel] for f in found]
    if several:
        print(format_table(ordered))
        tmp = out / "index.json.tmp"
        tmp.write_text(json.dumps(ordered, indent=2) + "\n")
        tmp.replace(out / "index.json")
        print(f"index: {out / 'index.json'}")
    elif ordered[0]["status"] == "done before":
        print(f"{found[0].name}: done before, outputs in {out} (pass --force to replay it again)")
    failed = [r for r in ordered if r["status"] == "failed"]
    for r in failed if not several else []:
        print(f"{r['recording']}: error: {r['error']}", file=sys.stderr)
    if failed and several:
        print(f"socialnav: error: {len(failed)} of {len(found)} recordings failed", file=sys.stderr)
    return ordered
