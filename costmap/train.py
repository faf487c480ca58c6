"""Training on scenes generated on the fly, in worker processes, deterministic from a seed.

Batch ``i`` is drawn from ``np.random.default_rng([seed, i])`` whichever worker makes it, so a run
resumed from a checkpoint sees exactly the data the uninterrupted run would have seen.

Started by ``torchrun`` (``WORLD_SIZE`` > 1 in the environment), training is data-parallel under
``torch.distributed`` (gloo on the CPU, nccl on GPUs): at step ``i`` process ``r`` of ``W`` trains
on global batch ``i·W + r``, so every process sees its own data and the whole run is reproducible
from the seed; the gradients are averaged; process 0 alone writes checkpoints and weights, shows
the progress bar and evaluates.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import queue
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from multiprocessing.process import BaseProcess
from pathlib import Path

import numpy as np
import torch
from torch import distributed as dist
from torch.nn import functional as F
from torch.nn.parallel import DistributedDataParallel

from costmap.errors import TrainingError
from costmap.generators import training_scene
from costmap.grid import GRID, INPUT_CHANNELS, GridSpec, rasterize
from costmap.model import save_weights
from costmap.nets import build, count_parameters
from costmap.scene_params import DEFAULT_MIXTURE, MIXTURES
from costmap.scenes import LabelConfig, Scene, label, queue_polyline

__all__ = [
    "PRECISIONS",
    "TrainConfig",
    "loss_weight",
    "make_batch",
    "mouth_mask",
    "native_precision",
    "train",
]

#: Training precisions (``TrainConfig.precision``).
PRECISIONS = ("bf16", "fp32")


def native_precision(device: str | None = None) -> str:
    """``bf16`` where bfloat16 runs on bf16 units (a CUDA GPU, or a CPU with AMX or AVX-512
    BF16: ``hw.CpuInfo.native_bf16``), ``fp32`` elsewhere: without them torch emulates
    bfloat16 in float32, slower than float32 itself."""
    from hw import cpu_info

    if device is not None and device.startswith("cuda"):
        return "bf16"
    if device is None and torch.cuda.is_available():
        return "bf16"
    return "bf16" if cpu_info().native_bf16 else "fp32"


@dataclass(frozen=True)
class TrainConfig:
    """Training parameters.

    Attributes:
        arch: network name (see ``costmap.nets.ARCHS``).
        samples: fresh samples per epoch and process (``samples // batch_size`` steps an epoch;
            W processes see W times as many samples in the same steps).
        epochs: number of epochs.
        batch_size: samples per step and process (the optimiser's batch is W times larger).
        lr: peak Adam learning rate (linear warm-up, then cosine decay to 2 % of it).
        warmup: warm-up steps.
        seed: seeds the weights' initialisation and every batch.
        workers: data-generating processes (0 generates in the training process), per training
            process.
        views: dihedral views (rotations by 90° and mirror images, exact on the grid) drawn from
            each generated scene; more views cost less generation but repeat scenes.
        checkpoint_every: steps between checkpoints.
        pos_weight: loss weight of obstacle cells relative to free ones; > 1 leans uncertain
            cells towards obstacles, so walls come out without gaps.
        goal_weight: extra loss weight within ≈ 1.5 m of the goal, where the U is closed and a
            weak cap lets a planner cut in at the front.
        mouth_weight: extra loss weight on the free cells of a queue's entrance (within
            ``mouth_radius`` of the walls' open end), where a false cap makes the goal unreachable.
        mouth_radius: size of that region [m].
        mixture: the training scenes (``costmap.scene_params.MIXTURES``): ``limits`` (the shipped
            weights: sparse and curved queues, groups by the goal added) or ``paper`` (the
            paper's families only).
        precision: ``"bf16"`` runs the network's forward pass under bfloat16 autocast (weights,
            optimiser and loss stay float32) on channels-last tensors: on this CPU (AMX) the
            network's step is 2.2× faster than ``"fp32"`` (``scripts/bench_train_step.py``).
        minutes: wall-clock training budget [min], or None. When set, the cosine decay runs on
            the fraction of the budget elapsed (warm-up included) instead of the steps, and
            training ends with the first step that finds it spent; ``samples`` and ``epochs``
            only bound the steps. Evaluation after an epoch does not count; checkpoints do. A
            run cut by the budget depends on the machine's speed: not reproducible step for step.
    """

    arch: str = "sunet"
    samples: int = 200_000
    epochs: int = 3
    batch_size: int = 64
    lr: float = 3e-3
    warmup: int = 200
    seed: int = 0
    workers: int = 1
    views: int = 2
    checkpoint_every: int = 250
    pos_weight: float = 1.5
    goal_weight: float = 2.0
    mouth_weight: float = 4.0
    mouth_radius: float = 1.2
    mixture: str = DEFAULT_MIXTURE
    precision: str = "bf16"
    minutes: float | None = None

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            msg = f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}"
            raise TrainingError(msg)
        if self.workers < 0:
            msg = f"workers must be ≥ 0 (0 generates in the training process), got {self.workers}"
            raise TrainingError(msg)
        if self.mixture not in MIXTURES:
            msg = f"unknown mixture {self.mixture!r}; choose one of {', '.join(MIXTURES)}"
            raise TrainingError(msg)
        if self.minutes is not None and not self.minutes > 0:
            msg = f"minutes must be positive (a training budget), got {self.minutes}"
            raise TrainingError(msg)

    @property
    def steps_per_epoch(self) -> int:
        return max(1, self.samples // self.batch_size)

    @property
    def total_steps(self) -> int:
        return self.steps_per_epoch * self.epochs


def _dihedral(a: np.ndarray, k: int) -> np.ndarray:
    """View k (0..7) of a (..., n, n) array: k % 4 quarter turns, mirrored when k ≥ 4.

    The grid is symmetric about the robot (an even number of cells), so every view of a valid
    scene is a valid scene with its label transformed the same way.
    """
    if k >= 4:
        a = a[..., :, ::-1]
    return np.rot90(a, k % 4, axes=(-2, -1))


def mouth_mask(scene: Scene, radius: float, spec: GridSpec = GRID) -> np.ndarray:
    """Boolean (n, n): cells within ``radius`` of the open end of the scene's queue walls."""
    mask = np.zeros((spec.size, spec.size), dtype=bool)
    if not scene.queue or scene.goal is None:
        return mask
    verts, u = queue_polyline(scene)
    end = verts[-1] + u * LabelConfig().tail_extension
    centres = spec.cell_to_world(*np.indices(mask.shape).reshape(2, -1))
    return (np.linalg.norm(centres - end, axis=1) <= radius).reshape(mask.shape)


def make_batch(
    seed: int,
    index: int,
    size: int,
    views: int,
    mouth_radius: float = 1.2,
    mixture: str = DEFAULT_MIXTURE,
    out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs (size, C, n, n), labels (size, 1, n, n) and queue-entrance masks (size, 1, n, n)
    of batch ``index``; the masks are 1 on free cells of a queue's entrance.

    The inputs are channels-last in memory (the strides of a (size, n, n, C) array), the layout
    the network trains in. ``out``: float32 arrays of those shapes to fill and return instead of
    new ones (any strides)."""
    rng = np.random.default_rng([seed, index])
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    ms: list[np.ndarray] = []
    while len(xs) < size:
        scene = training_scene(rng, mixture)
        x = rasterize(scene.people, scene.goal)
        y = label(scene)[None]
        m = (mouth_mask(scene, mouth_radius) & (y[0] < 0.5))[None]
        for k in rng.choice(8, size=views, replace=False):
            xs.append(_dihedral(x, int(k)))
            ys.append(_dihedral(y, int(k)))
            ms.append(_dihedral(m, int(k)))
    order = rng.permutation(len(xs))[:size]
    # each view copied once, straight into its batch slot (stacking, then indexing, copied the
    # batch twice: a quarter of the generator's time)
    if out is None:
        c, n = xs[0].shape[0], xs[0].shape[-1]
        x_out = np.empty((size, n, n, c), dtype=np.float32).transpose(0, 3, 1, 2)
        y_out, m_out = (np.empty((size, *parts[0].shape), dtype=np.float32) for parts in (ys, ms))
    else:
        x_out, y_out, m_out = out
    for j, i in enumerate(order):
        x_out[j], y_out[j], m_out[j] = xs[i], ys[i], ms[i]
    return x_out, y_out, m_out


def _slots(cfg: TrainConfig, count: int) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """``count`` batch buffers (inputs channels-last, labels, loss weights) in shared memory."""
    b, c, n = cfg.batch_size, INPUT_CHANNELS, GRID.size
    x = torch.empty((count, b, n, n, c)).share_memory_().permute(0, 1, 4, 2, 3)
    y, w = (torch.empty((count, b, 1, n, n)).share_memory_() for _ in range(2))
    return [(x[k], y[k], w[k]) for k in range(count)]


def _fill(cfg: TrainConfig, index: int, slot: tuple[torch.Tensor, ...], mouth: np.ndarray) -> None:
    """Global batch ``index`` (``make_batch``) and its loss weights written into ``slot``."""
    x, y, w = (t.numpy() for t in slot)
    make_batch(
        cfg.seed,
        index,
        cfg.batch_size,
        cfg.views,
        cfg.mouth_radius,
        cfg.mixture,
        out=(x, y, mouth),
    )
    loss_weight(cfg, x, y, mouth, out=w)


def _make_batches(
    cfg: TrainConfig,
    steps: range,
    rank: int,
    world: int,
    slots: list[tuple[torch.Tensor, ...]],
    free: mp.Queue,
    ready: mp.Queue,
) -> None:
    """A data worker: for each step, a free slot from ``free`` filled with the step's batch, its
    number and step posted to ``ready``; a traceback instead if it fails; ends on ``None``.
    Ctrl-C is the training process's to handle (it stops the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(1)
    mouth = np.empty((cfg.batch_size, 1, GRID.size, GRID.size), dtype=np.float32)
    try:
        for i in steps:
            k = free.get()
            if k is None:
                return
            _fill(cfg, i * world + rank, slots[k], mouth)
            ready.put((i, k))
    except Exception:  # the training process raises it
        ready.put((None, traceback.format_exc()))


class _Batches:
    """Batches (inputs, labels, loss weights) of steps ``start … stop-1`` of process ``rank`` of
    ``world``: step i trains on global batch ``i·world + rank``.

    ``cfg.workers`` processes make them (worker w of W the steps ``start + w (mod W)``), each into
    a ring of ``SLOTS`` buffers in shared memory that it reuses: a batch yielded stays valid until
    the next is asked for. (torch's DataLoader gave each batch new shared memory: 11 M page
    faults in two minutes of training, 13 % of its CPU time in the kernel; and the inputs came
    channels-first, copied again in the training process. This makes about 10 % more steps in
    the same time.) With no workers the training process makes them itself. Use as a context
    manager: leaving it stops the workers.
    """

    #: Buffers per worker: the worker runs up to ``SLOTS - 1`` batches ahead of the training.
    SLOTS = 4

    def __init__(
        self, cfg: TrainConfig, start: int, stop: int, rank: int = 0, world: int = 1
    ) -> None:
        self.cfg, self.start, self.stop, self.rank, self.world = cfg, start, stop, rank, world
        self.workers: list[tuple[BaseProcess, mp.Queue, mp.Queue, list]] = []

    def __enter__(self) -> _Batches:
        ctx = mp.get_context("fork")
        n = self.cfg.workers
        for w in range(n):
            slots = _slots(self.cfg, self.SLOTS)
            free, ready = ctx.Queue(), ctx.Queue()
            for k in range(self.SLOTS):
                free.put(k)
            steps = range(self.start + w, self.stop, n)
            args = (self.cfg, steps, self.rank, self.world, slots, free, ready)
            proc = ctx.Process(target=_make_batches, args=args, daemon=True)
            proc.start()
            self.workers.append((proc, free, ready, slots))
        return self

    def __exit__(self, *exc: object) -> None:
        for proc, free, _, _ in self.workers:
            if proc.is_alive():
                free.put(None)
        for proc, *_ in self.workers:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join()
        self.workers.clear()

    def __iter__(self) -> Iterator[tuple[torch.Tensor, ...]]:
        if not self.workers:
            slot = _slots(self.cfg, 1)[0]
            mouth = np.empty(slot[1].shape, dtype=np.float32)
            for i in range(self.start, self.stop):
                _fill(self.cfg, i * self.world + self.rank, slot, mouth)
                yield slot
            return
        for j, i in enumerate(range(self.start, self.stop)):
            proc, free, ready, slots = self.workers[j % len(self.workers)]
            while True:
                try:
                    got, k = ready.get(timeout=1.0)
                    break
                except queue.Empty:
                    if not proc.is_alive():
                        msg = f"the data worker for step {i} died (exit code {proc.exitcode})"
                        raise RuntimeError(msg) from None
            if got is None:
                msg = f"the data worker failed making step {i}:\n{k}"
                raise RuntimeError(msg)
            yield slots[k]
            free.put(k)


def loss_weight(
    cfg: TrainConfig,
    x: np.ndarray,
    y: np.ndarray,
    mouth: np.ndarray,
    out: np.ndarray | None = None,
) -> torch.Tensor:
    """Per-cell loss weights (size, 1, n, n) of a batch from ``make_batch``: 1, plus
    ``pos_weight - 1`` on obstacles, ``goal_weight`` where the goal's wide Gaussian exceeds 0.1
    (≈ 1.5 m around it) and ``mouth_weight`` on the queue's entrance; written into ``out``
    (float32) when given. Made in the data worker: in the training process it cost a sixth of a
    step."""
    g = INPUT_CHANNELS - 1  # the wider Gaussian rendering of the goal
    w = np.empty(y.shape, dtype=np.float32) if out is None else out
    np.multiply(y, cfg.pos_weight - 1.0, out=w)
    w += 1.0
    w += cfg.mouth_weight * mouth
    w += cfg.goal_weight * (x[:, g : g + 1] > 0.1)
    return torch.from_numpy(w)


def _lr_factor(cfg: TrainConfig, step: int, elapsed_s: float) -> float:
    """Learning rate of step ``step`` (0-based) relative to ``cfg.lr``.

    Linear warm-up over ``cfg.warmup`` steps, then cosine decay to 2 % over the remaining steps,
    or, with a budget (``cfg.minutes``), over the fraction of it elapsed after ``elapsed_s`` [s].
    """
    if step < cfg.warmup:
        return (step + 1) / cfg.warmup
    if cfg.minutes is None:
        t = (step - cfg.warmup) / max(1, cfg.total_steps - cfg.warmup)
    else:
        t = elapsed_s / (60.0 * cfg.minutes)
    return 0.02 + 0.98 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, t)))


def _checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt")


def _rank_world() -> tuple[int, int, int]:
    """(rank, world size, local rank): the process group's if one exists, else torchrun's
    environment (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``), else a single process."""
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size(), local
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1")), local


def _device(device: str | torch.device | None, local_rank: int) -> torch.device:
    """The training device: ``device``, or CUDA when available, else the CPU; a CUDA device
    without an index becomes ``cuda:LOCAL_RANK`` (one GPU per process)."""
    if device is None:
        device = "cuda" if torch.cuda.is_available() else "cpu"
    dev = torch.device(device)
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            msg = f"device {device!r}: no CUDA device is available; train on 'cpu' (--device cpu)"
            raise TrainingError(msg)
        if dev.index is None:
            dev = torch.device("cuda", local_rank)
        torch.cuda.set_device(dev)
    return dev


class _OnDevice(torch.nn.Module):
    """``net`` on another device, taking and returning CPU tensors (for ``evaluate``)."""

    def __init__(self, net: torch.nn.Module, device: torch.device) -> None:
        super().__init__()
        self.net, self.device = net, device

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.to(self.device)).cpu()


def train(
    cfg: TrainConfig,
    out: Path,
    *,
    resume: bool = False,
    command: str = "",
    evaluate: Callable[[torch.nn.Module], dict[str, float]] | None = None,
    progress: bool = True,
    stop_after: int | None = None,
    device: str | torch.device | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> dict[str, float]:
    """Train ``cfg.arch`` and write its weights to ``out`` (safetensors).

    A checkpoint ``out.ckpt`` (model, optimiser, step, elapsed time, configuration and number of
    processes; loadable with ``weights_only=True``) is written every ``cfg.checkpoint_every``
    steps, at each epoch's end and at the end.

    Data-parallel when started by ``torchrun`` with several processes (or inside a process group
    the caller made, which is then left to it): the group is made from the environment with the
    nccl backend on CUDA and gloo on the CPU, and destroyed at the end. Every process loads the
    checkpoint on ``resume`` (on several machines it must be on each, e.g. a shared file system);
    only process 0 writes files and calls ``evaluate`` while the others wait. The logged loss is
    the mean over the processes; with a budget, process 0's clock decides the learning rate and
    the last step for all.

    Args:
        cfg: parameters (``batch_size`` and ``samples`` are per process).
        out: weights file to write.
        resume: continue from ``out.ckpt`` (its configuration must equal ``cfg`` and it must have
            been written by as many processes: the data of a step depends on their number).
        command: the command line, recorded in the weights' metadata.
        evaluate: called with the network (taking and returning CPU tensors) after each epoch;
            its metrics are logged and stored. Its time does not count against ``cfg.minutes``.
        progress: show a progress bar.
        stop_after: end after this step with a checkpoint and no weights (as if interrupted).
        device: ``"cpu"``, ``"cuda"`` (``cuda:LOCAL_RANK`` for each process) or a device; None
            takes CUDA when available, else the CPU.
        clock: seconds, monotonic (``time.perf_counter``; tests pass a fake one).

    Returns:
        The final metrics: loss, step, train_s and whatever ``evaluate`` returned (on process 0;
        the others return the first three).

    Raises:
        FileNotFoundError: ``resume`` without a checkpoint.
        ValueError: a checkpoint of another configuration or number of processes, or no CUDA.
    """
    rank, world, local_rank = _rank_world()
    dev = _device(device, local_rank)
    owned = world > 1 and not dist.is_initialized()
    if owned:
        if dev.type == "cuda":
            dist.init_process_group("nccl", device_id=dev)
        else:
            dist.init_process_group("gloo")
    try:
        return _train(
            cfg,
            Path(out),
            rank=rank,
            world=world,
            dev=dev,
            resume=resume,
            command=command,
            evaluate=evaluate,
            progress=progress,
            stop_after=stop_after,
            clock=clock,
        )
    finally:
        if owned:
            dist.destroy_process_group()


def _train(
    cfg: TrainConfig,
    out: Path,
    *,
    rank: int,
    world: int,
    dev: torch.device,
    resume: bool,
    command: str,
    evaluate: Callable[[torch.nn.Module], dict[str, float]] | None,
    progress: bool,
    stop_after: int | None,
    clock: Callable[[], float],
) -> dict[str, float]:
    from tqdm import tqdm

    ckpt_path = _checkpoint_path(out)
    torch.manual_seed(cfg.seed)
    net = build(cfg.arch).to(dev).to(memory_format=torch.channels_last)
    model = net
    if world > 1:
        model = DistributedDataParallel(net, device_ids=[dev.index] if dev.type == "cuda" else None)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    step = 0
    elapsed = 0.0
    if resume:
        if not ckpt_path.is_file():
            msg = f"cannot resume: no checkpoint {ckpt_path}"
            raise FileNotFoundError(msg)
        state = torch.load(ckpt_path, map_location="cpu", weights_only=True)
        # fields added to TrainConfig later are missing from older checkpoints: their defaults
        # (checkpoints from before ``precision`` and ``mixture`` existed were trained in float32
        # on the paper's families)
        old = {"precision": "fp32", "mixture": "paper"}
        saved = {**asdict(TrainConfig()), **old, **state["config"]}
        if saved != asdict(cfg):
            msg = f"cannot resume: {ckpt_path} was made with {saved}, not {asdict(cfg)}"
            raise TrainingError(msg)
        saved_world = int(state.get("world_size", 1))
        if saved_world != world:
            msg = (
                f"cannot resume: {ckpt_path} was written by a run of {saved_world} process(es), "
                f"this one has {world}; resume with {saved_world} (the data of each step "
                "depends on the number of processes)"
            )
            raise TrainingError(msg)
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        step, elapsed = int(state["step"]), float(state["elapsed_s"])

    def save_checkpoint() -> None:
        tmp = ckpt_path.with_name(ckpt_path.name + ".tmp")
        ckpt_path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "step": step,
                "elapsed_s": elapsed,
                "config": asdict(cfg),
                "world_size": world,
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    budget = None if cfg.minutes is None else 60.0 * cfg.minutes
    spent = budget is not None and elapsed >= budget
    metrics: dict[str, float] = {}
    batches = _Batches(cfg, step, step if spent else cfg.total_steps, rank, world)
    bar = tqdm(
        total=cfg.total_steps,
        initial=step,
        unit="step",
        disable=not progress or rank != 0,
        desc=f"train {cfg.arch} ({count_parameters(net):,} params"
        + (f", {world} processes)" if world > 1 else ")"),
    )
    eval_net = net if dev.type == "cpu" else _OnDevice(net, dev)
    net.train()
    ema = None
    start = elapsed
    t0 = clock()
    paused = 0.0  # evaluation time, not counted against the budget nor in train_s
    with batches:
        for batch in batches:
            x, y, weight = (a.to(dev, non_blocking=True) for a in batch)
            x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=cfg.precision == "bf16"):
                logits = model(x)
            loss = F.binary_cross_entropy_with_logits(logits.float(), y, weight=weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            elapsed = start + clock() - t0 - paused
            value = loss.item()
            if world > 1:
                # one small collective: the mean loss, and process 0's clock for everyone
                shared = torch.tensor(
                    [value, elapsed if rank == 0 else 0.0], dtype=torch.float64, device=dev
                )
                dist.all_reduce(shared)
                value, elapsed = shared[0].item() / world, shared[1].item()
            lr = cfg.lr * _lr_factor(cfg, step, elapsed)
            for group in opt.param_groups:
                group["lr"] = lr
            opt.step()
            step += 1
            ema = value if ema is None else 0.98 * ema + 0.02 * value
            bar.update(1)
            bar.set_postfix(loss=f"{ema:.4f}", lr=f"{lr:.1e}")
            epoch_end = step % cfg.steps_per_epoch == 0
            stopping = stop_after is not None and step >= stop_after
            spent = budget is not None and elapsed >= budget
            last = step == cfg.total_steps or spent
            if step % cfg.checkpoint_every == 0 or epoch_end or last or stopping:
                metrics = {"loss": float(ema), "step": float(step), "train_s": elapsed}
                if rank == 0:
                    if epoch_end and evaluate is not None:
                        t_eval = clock()
                        net.eval()
                        metrics.update(evaluate(eval_net))
                        net.train()
                        bar.write(
                            f"epoch {step // cfg.steps_per_epoch}: "
                            + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items())
                        )
                        paused += clock() - t_eval
                    save_checkpoint()
                if world > 1:
                    dist.barrier()
            if stopping:
                bar.close()
                return metrics
            if spent:
                break
    bar.close()
    metrics.update(step=float(step), train_s=elapsed)
    if rank == 0:
        net.eval()
        save_weights(
            net,
            cfg.arch,
            out,
            {
                "config": str(asdict(cfg)),
                "command": command,
                "steps": str(step),
                "world_size": str(world),
                "metrics": str({k: round(v, 5) for k, v in metrics.items()}),
            },
        )
    if world > 1:
        dist.barrier()
    return metrics
