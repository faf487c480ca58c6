"""What a run is made of, from its ``Config``: the thread policy, the detector and the social
cost model. Replay (one process, ``--jobs`` workers, Ray actors), the live nodes and the demo
all start here, once, so the threads are set in one place.

The thread policy (``thread_policy``), for a run of ``run_frames`` on C CPUs shared by P
processes (C/P each): the detector's OpenVINO threads ``threads`` (default: half of C/P, at
least 1: on two cores the detector computes on one while decoding, localisation, tracking, the
network and the writers use the other; ``scripts/bench_replay.py --threads``), the social
network one OpenVINO thread (a map is 0.7 ms), torch's intra-op threads C/P (only the PyTorch
detector and batch predictions use torch).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from socialnav.config import FULL_EVERY, Config

__all__ = ["Runtime", "ThreadPolicy", "load_runtime", "make_detector", "thread_policy"]


@dataclass(frozen=True)
class ThreadPolicy:
    """Threads of one process (see the module docstring).

    Attributes:
        detector: OpenVINO inference threads of the detector.
        network: OpenVINO inference threads of the social network.
        torch: torch's intra-op threads.
    """

    detector: int
    network: int
    torch: int

    def apply(self) -> None:
        """Set torch's threads (OpenVINO's are given to each compiled model)."""
        import torch

        torch.set_num_threads(self.torch)

    def describe(self) -> str:
        return f"threads: detector {self.detector}, network {self.network}, torch {self.torch}"


def thread_policy(cfg: Config, *, cpus: int | None = None) -> ThreadPolicy:
    """The threads of a process that may use ``cpus`` CPUs (default: all of this process's;
    a replay worker of P on C CPUs: C/P), ``cfg.threads`` for the detector when set."""
    from hw import cpu_info

    share = max(1, cpus or cpu_info().cpus)
    detector = cfg.threads or max(1, share // 2)
    return ThreadPolicy(detector=detector, network=1, torch=cfg.threads or share)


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
) -> Any:
    """The person detector for ``backend`` (``auto``: the fastest one installed for ``device``)
    on ``device`` (``cpu``, ``cuda``, ``cuda:N``; ``auto``: a CUDA GPU when there is one); with
    ``full_every`` > 1 it runs ``imgsz`` every ``full_every`` frames and ``fast_imgsz`` between.
    ``precision``: ``auto`` (INT8 where this CPU runs it, quantized on the sample world's
    frames on first use: ``socialnav.sample.calibration_images``), ``fp32`` or ``int8``;
    ``threads``: OpenVINO's inference threads."""
    from perception.backends import make_backend
    from socialnav.sample import calibration_images

    return make_backend(
        backend,
        imgsz=imgsz,
        conf=conf,
        fast_imgsz=fast_imgsz,
        full_every=full_every,
        device=device,
        precision=precision,
        threads=threads,
        calibration=calibration_images,
    )


@dataclass(frozen=True)
class Runtime:
    """The loaded parts of a run."""

    detector: Any
    model: Any
    threads: ThreadPolicy


def load_runtime(cfg: Config, *, cpus: int | None = None) -> Runtime:
    """Apply the thread policy for ``cpus`` CPUs (``thread_policy``), load the detector and the
    social cost model.

    Raises:
        costmap.errors.ModelError, perception.errors.PerceptionError, ValueError: a model or
            detector cannot be loaded.
    """
    from costmap.model import load_model

    policy = thread_policy(cfg, cpus=cpus)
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
    )
    return Runtime(detector, load_model(cfg.model, threads=policy.network), policy)
