"""What a run is made of, from its ``Config``: the thread policy, the detector and the social
cost model. Replay (one process, ``--jobs`` workers, Ray actors), the live nodes and the demo
all start here, once, so the threads are set in one place.

The thread policy (``thread_policy``), for a run of ``run_frames`` on C CPUs shared by P
processes (N = C/P each): the detector computes two frames at once (two OpenVINO streams, from
two threads: ``run_frames``) when N ≥ 2, each stream with ``threads`` threads (default: N/4, at
least 1); the social network one OpenVINO thread (a map is 0.7 ms); torch's intra-op threads
N (only the PyTorch detector and batch predictions use torch). On two cores that is two
single-threaded detections beside decoding, localisation, tracking, the network and the
writers: the rest of the pipeline fills the gaps the detector leaves, where one stream of one
or two threads left the detector the bottleneck (``scripts/bench_replay.py --threads``,
``--streams``; README "Speed"). A live node runs in lockstep (one frame in flight,
``run_frames``): one stream of all N CPUs (capped to AVX2, ROS 1 at 10 Hz: p95 121 ms against
144 with two streams of one).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from socialnav.config import FULL_EVERY, Config

__all__ = ["Runtime", "ThreadPolicy", "load_runtime", "make_detector", "thread_policy"]


@dataclass(frozen=True)
class ThreadPolicy:
    """Threads of one process (see the module docstring).

    Attributes:
        detector: OpenVINO inference threads of each of the detector's streams.
        network: OpenVINO inference threads of the social network.
        torch: torch's intra-op threads.
        streams: the detector's streams (frames detected at once).
    """

    detector: int
    network: int
    torch: int
    streams: int = 1

    def apply(self) -> None:
        """Set torch's threads (OpenVINO's are given to each compiled model)."""
        import torch

        torch.set_num_threads(self.torch)

    def describe(self) -> str:
        return (
            f"threads: detector {self.streams} × {self.detector}, network {self.network}, "
            f"torch {self.torch}"
        )


def thread_policy(
    cfg: Config, *, cpus: int | None = None, streams: int | None = None
) -> ThreadPolicy:
    """The threads of a process that may use ``cpus`` CPUs (default: all of this process's;
    a replay worker of P on C CPUs: C/P); ``cfg.threads`` per detector stream when set,
    ``streams`` to choose them (benchmarks)."""
    from hw import cpu_info

    share = max(1, cpus or cpu_info().cpus)
    streams = streams or (2 if share >= 2 else 1)
    detector = cfg.threads or (share if streams == 1 else max(1, share // (2 * streams)))
    return ThreadPolicy(detector=detector, network=1, torch=share, streams=streams)


def make_detector(
    backend: str = "auto",
    imgsz: int = 640,
    conf: float = 0.25,
    fast_imgsz: int = 320,
    full_every: int = FULL_EVERY,
    *,
    device: str = "cpu",
    precision: str = "auto",
    threads: int | None = None,
    streams: int = 1,
    full_band: bool = True,
) -> Any:
    """The person detector for ``backend`` (``auto``: the fastest one installed for ``device``)
    on ``device`` (``cpu``, ``cuda``, ``cuda:N``; ``auto``: a CUDA GPU when there is one); with
    ``full_every`` > 1 it runs ``imgsz`` every ``full_every`` frames and ``fast_imgsz`` between.
    ``precision``: ``auto`` (INT8 where this CPU runs it, quantized on the sample world's
    frames on first use: ``sampleworld.sprites.calibration_images``), ``fp32`` or ``int8``;
    ``threads``: OpenVINO's inference threads of each of ``streams`` streams; ``full_band``:
    the full size on the rows where far people can stand only (``perception.band``)."""
    from perception.backends import make_backend
    from sampleworld.sprites import calibration_images

    return make_backend(
        backend,
        imgsz=imgsz,
        conf=conf,
        fast_imgsz=fast_imgsz,
        full_every=full_every,
        device=device,
        precision=precision,
        threads=threads,
        streams=streams,
        calibration=calibration_images,
        full_band=full_band,
    )


@dataclass(frozen=True)
class Runtime:
    """The loaded parts of a run."""

    detector: Any
    model: Any
    threads: ThreadPolicy


def load_runtime(cfg: Config, *, cpus: int | None = None, streams: int | None = None) -> Runtime:
    """Apply the thread policy for ``cpus`` CPUs (``thread_policy``), load the detector and the
    social cost model.

    Raises:
        costmap.errors.ModelError, perception.errors.PerceptionError, ValueError: a model or
            detector cannot be loaded.
    """
    from costmap.model import load_model

    policy = thread_policy(cfg, cpus=cpus, streams=streams)
    policy.apply()
    detector = make_detector(
        cfg.detector,
        cfg.imgsz,
        cfg.conf,
        cfg.fast_imgsz,
        cfg.full_every,
        device=cfg.device,
        precision=cfg.precision,
        threads=policy.detector,
        streams=policy.streams,
        full_band=cfg.full_band,
    )
    return Runtime(detector, load_model(cfg.model, threads=policy.network), policy)


def rerun_sink(cfg: Config, name: str, path: Path | None = None) -> Any:
    """The rerun sink ``cfg.rerun`` asks for: a viewer (``rerun+http://…``) or the ``.rrd`` file
    ``path`` (default ``cfg.rerun``), with ``cfg.rerun_depth``'s depth; None without rerun."""
    if cfg.rerun is None:
        return None
    from socialnav.viz.rerun_sink import DEPTH_MODES, RerunSink

    every, scale = DEPTH_MODES[cfg.rerun_depth]
    if cfg.rerun_viewer:
        return RerunSink(None, name, url=cfg.rerun, depth_every=every, depth_scale=scale)
    return RerunSink(path or Path(cfg.rerun), name, depth_every=every, depth_scale=scale)
