"""Training on scenes generated on the fly, in worker processes, deterministic from a seed.

Batch ``i`` is drawn from ``np.random.default_rng([seed, i])`` whichever worker makes it, so a run
resumed from a checkpoint sees exactly the data the uninterrupted run would have seen.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from costmap.grid import GRID, INPUT_CHANNELS, GridSpec, rasterize
from costmap.model import save_weights
from costmap.nets import build, count_parameters
from costmap.scenes import LabelConfig, Scene, label, queue_polyline, training_scene

__all__ = ["TrainConfig", "make_batch", "mouth_mask", "train"]


@dataclass(frozen=True)
class TrainConfig:
    """Training parameters.

    Attributes:
        arch: network name (see ``costmap.nets.ARCHS``).
        samples: fresh samples per epoch.
        epochs: number of epochs.
        batch_size: samples per step.
        lr: peak Adam learning rate (linear warm-up, then cosine decay to 2 % of it).
        warmup: warm-up steps.
        seed: seeds the weights' initialisation and every batch.
        workers: data-generating processes (0 generates in the training process).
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
    seed: int, index: int, size: int, views: int, mouth_radius: float = 1.2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs (size, C, n, n), labels (size, 1, n, n) and queue-entrance masks (size, 1, n, n)
    of batch ``index``; the masks are 1 on free cells of a queue's entrance."""
    rng = np.random.default_rng([seed, index])
    xs, ys, ms = [], [], []
    while len(xs) < size:
        scene = training_scene(rng)
        x = rasterize(scene.people, scene.goal)
        y = label(scene)[None]
        m = (mouth_mask(scene, mouth_radius) & (y[0] < 0.5))[None]
        for k in rng.choice(8, size=views, replace=False):
            xs.append(_dihedral(x, int(k)))
            ys.append(_dihedral(y, int(k)))
            ms.append(_dihedral(m, int(k)))
    order = rng.permutation(len(xs))[:size]
    return (
        np.ascontiguousarray(np.stack(xs)[order], dtype=np.float32),
        np.ascontiguousarray(np.stack(ys)[order], dtype=np.float32),
        np.ascontiguousarray(np.stack(ms)[order], dtype=np.float32),
    )


class _Batches(IterableDataset):
    """Batches ``start, start+1, …, stop-1``; worker w of W makes those with index ≡ w (mod W)."""

    def __init__(self, cfg: TrainConfig, start: int, stop: int) -> None:
        self.cfg, self.start, self.stop = cfg, start, stop

    def __iter__(self) -> Iterator[tuple[torch.Tensor, ...]]:
        info = get_worker_info()
        w, n = (info.id, info.num_workers) if info is not None else (0, 1)
        torch.set_num_threads(1)
        for i in range(self.start + w, self.stop, n):
            batch = make_batch(
                self.cfg.seed, i, self.cfg.batch_size, self.cfg.views, self.cfg.mouth_radius
            )
            yield tuple(torch.from_numpy(a) for a in batch)


def _lr_factor(cfg: TrainConfig) -> Callable[[int], float]:
    def f(step: int) -> float:
        if step < cfg.warmup:
            return (step + 1) / cfg.warmup
        t = (step - cfg.warmup) / max(1, cfg.total_steps - cfg.warmup)
        return 0.02 + 0.98 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, t)))

    return f


def _checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt")


def train(
    cfg: TrainConfig,
    out: Path,
    *,
    resume: bool = False,
    command: str = "",
    evaluate: Callable[[torch.nn.Module], dict[str, float]] | None = None,
    progress: bool = True,
    stop_after: int | None = None,
) -> dict[str, float]:
    """Train ``cfg.arch`` and write its weights to ``out`` (safetensors).

    A checkpoint ``out.ckpt`` (model, optimiser, schedule, step; loadable with
    ``weights_only=True``) is written every ``cfg.checkpoint_every`` steps and at each epoch's end.

    Args:
        cfg: parameters.
        out: weights file to write.
        resume: continue from ``out.ckpt`` (its configuration must equal ``cfg``).
        command: the command line, recorded in the weights' metadata.
        evaluate: called with the network after each epoch; its metrics are logged and stored.
        progress: show a progress bar.
        stop_after: end after this step with a checkpoint and no weights (as if interrupted).

    Returns:
        The final metrics (loss and whatever ``evaluate`` returned).
    """
    from tqdm import tqdm

    out = Path(out)
    ckpt_path = _checkpoint_path(out)
    torch.manual_seed(cfg.seed)
    net = build(cfg.arch)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, _lr_factor(cfg))
    step = 0
    elapsed = 0.0
    if resume:
        if not ckpt_path.is_file():
            msg = f"cannot resume: no checkpoint {ckpt_path}"
            raise FileNotFoundError(msg)
        state = torch.load(ckpt_path, weights_only=True)
        if state["config"] != asdict(cfg):
            msg = f"cannot resume: {ckpt_path} was made with {state['config']}, not {asdict(cfg)}"
            raise ValueError(msg)
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        sched.load_state_dict(state["sched"])
        step, elapsed = int(state["step"]), float(state["elapsed_s"])

    def save_checkpoint() -> None:
        tmp = ckpt_path.with_name(ckpt_path.name + ".tmp")
        ckpt_path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "sched": sched.state_dict(),
                "step": step,
                "elapsed_s": elapsed,
                "config": asdict(cfg),
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    metrics: dict[str, float] = {}
    loader = DataLoader(
        _Batches(cfg, step, cfg.total_steps),
        batch_size=None,
        num_workers=cfg.workers,
        prefetch_factor=4 if cfg.workers else None,
        persistent_workers=False,
    )
    bar = tqdm(
        total=cfg.total_steps,
        initial=step,
        unit="step",
        disable=not progress,
        desc=f"train {cfg.arch} ({count_parameters(net):,} params)",
    )
    net.train()
    ema = None
    t0 = time.perf_counter()
    goal_blur = INPUT_CHANNELS - 1  # the wider Gaussian rendering of the goal
    for x, y, mouth in loader:
        weight = (
            1.0
            + (cfg.pos_weight - 1.0) * y
            + cfg.goal_weight * (x[:, goal_blur : goal_blur + 1] > 0.1)
            + cfg.mouth_weight * mouth
        )
        loss = F.binary_cross_entropy_with_logits(net(x), y, weight=weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        step += 1
        ema = loss.item() if ema is None else 0.98 * ema + 0.02 * loss.item()
        bar.update(1)
        bar.set_postfix(loss=f"{ema:.4f}", lr=f"{sched.get_last_lr()[0]:.1e}")
        epoch_end = step % cfg.steps_per_epoch == 0
        stopping = stop_after is not None and step >= stop_after
        if step % cfg.checkpoint_every == 0 or epoch_end or step == cfg.total_steps or stopping:
            elapsed += time.perf_counter() - t0
            t0 = time.perf_counter()
            metrics = {"loss": float(ema), "step": float(step), "train_s": elapsed}
            if epoch_end and evaluate is not None:
                net.eval()
                metrics.update(evaluate(net))
                net.train()
                bar.write(
                    f"epoch {step // cfg.steps_per_epoch}: "
                    + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items())
                )
                t0 = time.perf_counter()
            save_checkpoint()
        if stopping:
            bar.close()
            return metrics
    bar.close()
    elapsed += time.perf_counter() - t0
    metrics["train_s"] = elapsed
    net.eval()
    save_weights(
        net,
        cfg.arch,
        out,
        {
            "config": str(asdict(cfg)),
            "command": command,
            "metrics": str({k: round(v, 5) for k, v in metrics.items()}),
        },
    )
    return metrics
