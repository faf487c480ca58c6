"""``socialnav replay --ray``: recordings as tasks on the actors of a Ray cluster.

Each actor is a ``ReplayWorker``: it loads one detector and one model on its first recording and
keeps them for every later one (loading YOLO and the network costs about a second; a recording
of a minute costs ~30 s of a core). The driver hands each idle actor the next recording and
collects one summary per recording, so a recording that fails, or an actor that dies, is one
failed row and the others go on (a dead actor is replaced).

Outputs: before the first task every actor is asked whether it sees a marker file the driver
wrote under ``--out``. When all do (one machine, or ``--out`` on storage shared by the nodes, at
the same path), actors write the outputs there themselves, published atomically as in a local
run. Otherwise each actor replays into a temporary folder of its own and returns the outputs as
one tar archive, which the driver unpacks under ``--out`` (staged, then renamed into place): the
results travel over Ray's object store, so the network carries each recording's outputs (a few
MB a minute; the rerun recording too when asked) but not its input. Input recordings must be
readable by the workers at the path given to the driver (shared storage), in either case.
The table says which it was (``written_by``: ``worker`` or ``driver``).
"""

from __future__ import annotations

import io
import logging
import os
import shutil
import tarfile
import tempfile
import uuid
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from socialnav.config import Config
from socialnav.errors import SocialnavError
from socialnav.replay.collection import Job, ReplayWorker, Runner, failure

__all__ = ["ClusterError", "actor_plan", "ray_runner"]

INSTALL = "pip install 'socialnav[cluster]'"


class ClusterError(SocialnavError):
    """Ray is missing or the cluster cannot be reached (one line for the user)."""


class _Actor:
    """The body of a Ray actor: a ReplayWorker, and the two ways of handing outputs back."""

    def __init__(self, cfg: Config, threads: int) -> None:
        from perception.detector import stay_offline

        stay_offline()  # a worker process of its own: the CLI's settings did not reach it
        self.worker = ReplayWorker(cfg, cpus=threads)  # the CPUs Ray gave it

    def sees(self, marker: str) -> bool:
        return Path(marker).is_file()

    def replay_in_place(self, job: Job) -> dict[str, Any]:
        return self.worker.replay(job)

    def replay_and_return(self, job: Job) -> tuple[dict[str, Any], bytes | None]:
        """Replay into a temporary folder; the summary and the outputs as a tar archive."""
        with tempfile.TemporaryDirectory(prefix="socialnav-ray-") as tmp:
            local = Path(tmp) / "out"
            rerun = self.worker.cfg.rerun
            cfg = self.worker.cfg
            if rerun is not None and not cfg.rerun_viewer:
                # the rerun recording goes into the archive too, beside the outputs
                self.worker.cfg = replace(cfg, rerun=str(Path(tmp) / "rrd"))
            try:
                summary = self.worker.replay(replace(job, out=local, force=True))
            finally:
                self.worker.cfg = cfg
            if "error" in summary:
                return summary, None
            buf = io.BytesIO()
            with tarfile.open(fileobj=buf, mode="w") as tar:
                tar.add(local, arcname="out")
                if (Path(tmp) / "rrd").is_dir():
                    tar.add(Path(tmp) / "rrd", arcname="rrd")
            return summary, buf.getvalue()


def _unpack(archive: bytes, job: Job, rerun: str | None, summary: dict[str, Any]) -> None:
    """Put a returned archive's outputs at ``job.out`` (staged beside it, then renamed)."""
    from bags.writer import publish, staging_dir

    stage = staging_dir(job.out)
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(stage, filter="data")
        (stage / "out").rename(stage / job.out.name)
        rrds = sorted((stage / "rrd").rglob("*.rrd")) if (stage / "rrd").is_dir() else []
        if rrds and rerun is not None:
            from socialnav.replay.collection import rrd_path

            dest = rrd_path(Path(rerun), job.found, job.several)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(rrds[0]), dest)
            summary["rerun"] = str(dest)
        shutil.rmtree(stage / "rrd", ignore_errors=True)
        if job.out.exists() and not job.force:
            msg = f"{job.out} exists; pass --force to replace it"
            raise FileExistsError(msg)
        job.out.parent.mkdir(parents=True, exist_ok=True)
        publish(stage, job.out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    summary["output"] = str(job.out)


def _connect(address: str | None) -> Any:
    try:
        import ray
    except ImportError as err:
        msg = f"--ray needs Ray, which is not installed: {INSTALL}"
        raise ClusterError(msg) from err
    target = address or os.environ.get("RAY_ADDRESS") or "auto"
    host, _, port = target.removeprefix("ray://").rpartition(":")
    if host and port.isdigit():  # ray.init retries an address where nothing listens for minutes
        import socket

        try:
            socket.create_connection((host, int(port)), timeout=5).close()
        except OSError as err:
            msg = (
                f"--ray {target}: no Ray cluster there ({err.strerror or err}); start one with "
                "`ray start --head` or give its address (HOST:PORT or ray://HOST:10001)"
            )
            raise ClusterError(msg) from err
    try:
        ray.init(address=target, log_to_driver=False, logging_level=logging.ERROR)
    except ray.exceptions.AuthenticationError as err:
        said = str(err).split(". ")[0]  # Ray's first sentence: what is wrong with the token
        msg = (
            f"--ray {target}: the cluster refused this machine's authentication ({said}): copy "
            "the token `ray get-auth-token` prints on the head to ~/.ray/auth_token here (or to "
            "a file named by RAY_AUTH_TOKEN_PATH); only on a private network may every node "
            "and this machine run with RAY_AUTH_MODE=disabled instead"
        )
        raise ClusterError(msg) from err
    except (ConnectionError, RuntimeError, ValueError) as err:
        msg = (
            f"--ray {target}: no Ray cluster there ({str(err).splitlines()[0]}); start one with "
            "`ray start --head` or give its address (HOST:PORT or ray://HOST:10001)"
        )
        raise ClusterError(msg) from err
    return ray


def ray_runner(address: str | None, *, actors: int | None = None, threads: int = 1) -> Runner:
    """A runner for ``run_replays`` on the Ray cluster at ``address`` (``auto``: the one this
    machine belongs to, or ``RAY_ADDRESS``; ``HOST:PORT``; ``ray://HOST:PORT`` for Ray Client).

    Args:
        address: the cluster.
        actors: how many actors (default: one per CPU of the cluster, ``threads`` each).
        threads: torch threads (and Ray CPUs) per actor.
    """

    def run(work: list[Job], cfg: Config) -> Iterable[tuple[Job, dict[str, Any]]]:
        return _run(work, cfg, address, actors, threads)

    return run


def actor_plan(
    resources: dict[str, float], device: str, threads: int, actors: int | None, jobs: int
) -> tuple[int, int, str]:
    """How many actors, the GPUs each asks Ray for, and the device each runs on.

    ``cpu``: CPU actors, ``threads`` CPUs each (default one per ``threads`` of the cluster's CPUs).
    ``cuda``: one GPU per actor (Ray gives it one and hides the others, so it runs on ``cuda``),
    at most as many actors as the cluster has GPUs. ``auto``: ``cuda`` on a cluster with GPUs,
    else ``cpu``. Never more actors than ``jobs``.

    Raises:
        ClusterError: ``cuda`` on a cluster without GPUs, or ``cuda:N`` (a GPU of one machine).
    """
    gpus = int(resources.get("GPU", 0))
    if device.startswith("cuda:"):
        msg = (
            f"--device {device} names a GPU of one machine; with --ray each actor gets a GPU "
            "of its own from Ray: use --device cuda"
        )
        raise ClusterError(msg)
    if device == "cuda" and gpus == 0:
        msg = "--device cuda: the Ray cluster has no GPUs (ray status lists its resources)"
        raise ClusterError(msg)
    on_gpu = device == "cuda" or (device == "auto" and gpus > 0)
    n = max(1, min(jobs, actors or int(resources.get("CPU", 1)) // threads))
    if on_gpu:
        n = min(n, gpus)
    return n, int(on_gpu), "cuda" if on_gpu else "cpu"


def _run(
    work: list[Job], cfg: Config, address: str | None, actors: int | None, threads: int
) -> Iterator[tuple[Job, dict[str, Any]]]:
    if not work:
        return
    ray = _connect(address)
    try:
        n, gpus, device = actor_plan(
            ray.cluster_resources(), cfg.device, threads, actors, len(work)
        )
        cfg = replace(cfg, device=device)
        remote = ray.remote(num_cpus=threads, num_gpus=gpus, max_restarts=0)(_Actor)
        pool = [remote.remote(cfg, threads) for _ in range(n)]
        out_root = work[0].out
        while out_root.parent != out_root and not out_root.exists():
            out_root = out_root.parent
        marker = out_root / f".socialnav-ray-{uuid.uuid4().hex}"
        marker.write_text("does this worker see the driver's --out?\n")
        try:
            shared = all(ray.get([a.sees.remote(str(marker.resolve())) for a in pool]))
        finally:
            marker.unlink()
        rerun = cfg.rerun
        todo = [replace(j, out=j.out.resolve()) for j in reversed(work)]
        running: dict[Any, tuple[Any, Job]] = {}

        def submit(actor: Any) -> None:
            job = todo.pop()
            ref = (
                actor.replay_in_place.remote(job) if shared else actor.replay_and_return.remote(job)
            )
            running[ref] = (actor, job)

        for a in pool:
            if todo:
                submit(a)
        while running:
            (ref,), _ = ray.wait(list(running), num_returns=1)
            actor, job = running.pop(ref)
            try:
                result = ray.get(ref)
                summary, archive = (result, None) if shared else result
                if archive is not None:
                    _unpack(archive, job, rerun, summary)
                summary["written_by"] = "worker" if shared else "driver"
            except ray.exceptions.RayActorError as err:
                summary = failure(
                    job.found, f"its Ray actor died while replaying it ({_line(err)})"
                )
                actor = remote.remote(cfg, threads)  # the actor died: a fresh one goes on
            except (ray.exceptions.RayError, OSError) as err:
                summary = failure(job.found, _line(err))
            yield job, summary
            if todo:
                submit(actor)
    finally:
        ray.shutdown()


def _line(err: BaseException) -> str:
    """The last meaningful line of a (remote) error."""
    lines = [x.strip() for x in str(err).splitlines() if x.strip()]
    return lines[-1] if lines else type(err).__name__
