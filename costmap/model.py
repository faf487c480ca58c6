"""Trained social cost models: weights on disk (safetensors) and inference.

>>> model = load_model()                      # the shipped default weights
>>> cost = model.predict(people_xy, goal_xy)  # (120, 120) float32 in [0, 1]
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch.nn import functional as F

from costmap.errors import ModelError
from costmap.grid import GRID, INPUT_CHANNELS, GridSpec, rasterize
from costmap.nets import ARCHS, build

__all__ = [
    "CLOSING",
    "DEFAULT_WEIGHTS",
    "RUNTIMES",
    "ClosedNet",
    "CostModel",
    "load_model",
    "save_weights",
    "sliding_max",
]

DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "sunet.safetensors"


def save_weights(net: torch.nn.Module, arch: str, path: Path, meta: dict[str, str]) -> None:
    """Write a state dict as safetensors with the architecture name and ``meta`` in its header.

    Written to a temporary name first and renamed, so a crash never leaves half a file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tensors = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    save_file(tensors, str(tmp), metadata={"arch": arch, **meta})
    tmp.replace(path)


def _read_arch(path: Path) -> tuple[str, dict[str, str]]:
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata() or {}
    arch = meta.get("arch")
    if arch not in ARCHS:
        msg = f"{path}: no known architecture in the weights' metadata (arch={arch!r})"
        raise ModelError(msg)
    return arch, meta


#: Size of the grey closing applied to the network's maps (cells; 1 turns it off).
CLOSING = 3

#: Cells along the grid's edge left as the network made them by the closing (0.4 m).
CLOSING_BORDER = 2


class ClosedNet(torch.nn.Module):
    """``net`` followed by a grey closing of its logits: a ``size``×``size`` maximum filter, then
    a minimum filter of the same size. It fills gaps up to ``size - 1`` cells (0.4 m) wide in a
    wall of cost and leaves wider openings, like a queue's 0.9 m entrance, as they were; the
    sigmoid is increasing, so closing logits closes costs the same way.

    The outermost ``CLOSING_BORDER`` cells keep the network's values: there the filters see only
    the grid's side of a cell, and a queue leaving the grid has its entrance at the edge, often
    only faintly open (closed there, the previous weights found no path into the demo's mixed
    scene)."""

    def __init__(self, net: torch.nn.Module, size: int, cells: int = GRID.size) -> None:
        super().__init__()
        self.net, self.size = net, size
        self.inner: torch.Tensor
        b = CLOSING_BORDER
        inner = torch.zeros(1, 1, cells, cells, dtype=torch.bool)
        inner[..., b:-b, b:-b] = True
        self.register_buffer("inner", inner, persistent=False)  # a constant of the traced graph

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        logits = self.net(x)
        closed = -sliding_max(-sliding_max(logits, self.size), self.size)
        return torch.where(self.inner, closed, logits)


def sliding_max(x: torch.Tensor, size: int) -> torch.Tensor:
    """``F.max_pool2d(x, size, stride=1, padding=size // 2)`` for an odd ``size``, computed as a
    maximum of shifted copies, first along rows, then along columns (the same values exactly).
    On a one-channel 120×120 map at batch 1 torch's pooling kernel took about 0.4 ms a call on
    this CPU (torch profiler); with the shifts a closed map is 0.5 ms faster (``costmap/MODEL.md``,
    "Speed")."""
    if size < 1 or size % 2 == 0:
        msg = f"sliding_max: size must be an odd number of cells ≥ 1, got {size}"
        raise ModelError(msg)
    p = size // 2
    padded = F.pad(x, (p, p, p, p), value=float("-inf"))
    n, m = padded.shape[-2:]
    rows = padded[..., :, : m - 2 * p]
    for i in range(1, size):
        rows = torch.maximum(rows, padded[..., :, i : m - 2 * p + i])
    out = rows[..., : n - 2 * p, :]
    for i in range(1, size):
        out = torch.maximum(out, rows[..., i : n - 2 * p + i, :])
    return out


#: Runtimes of a single map (``CostModel.runtime``): batches always run in torch.
RUNTIMES = ("auto", "openvino", "torch")


class CostModel:
    """A network with its weights, ready for inference on the CPU.

    The network's map is closed (``closing``, default ``CLOSING``; ``ClosedNet``): a gap of one or
    two cells in a wall of social cost lets a planner cut in but no robot through.

    One map at a time (the pipeline's case) runs in OpenVINO where it is installed
    (``runtime``): 0.7 ms against torch's 1.6 ms at one thread on an AVX-512 CPU
    (``scripts/bench_costmap.py``), in float32 (its bfloat16 moves logits by up to 0.8), the
    costs within 1e-5 of torch's. Batches (evaluation, training checks) run in torch.

    Args:
        net: the network (eval mode is set here).
        arch: its architecture name.
        meta: metadata of the weights (training command, seed, metrics).
        threads: OpenVINO's threads for a single map (None: 1); torch's are the process's
            (``socialnav.runtime``).
        closing: size of the grey closing (odd; 1: the network's map as it is).
        runtime: ``auto`` (OpenVINO when installed), ``openvino`` or ``torch``.
    """

    def __init__(
        self,
        net: torch.nn.Module,
        arch: str,
        meta: dict[str, str] | None = None,
        spec: GridSpec = GRID,
        threads: int | None = None,
        closing: int = CLOSING,
        runtime: str = "auto",
    ) -> None:
        if closing < 1 or closing % 2 == 0:
            msg = f"closing must be an odd number of cells ≥ 1, got {closing}"
            raise ModelError(msg)
        if runtime not in RUNTIMES:
            msg = f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}"
            raise ModelError(msg)
        if runtime == "auto":
            import importlib.util

            runtime = "openvino" if importlib.util.find_spec("openvino") else "torch"
        self.arch = arch
        self.meta = dict(meta or {})
        self.spec = spec
        self.runtime, self.threads = runtime, threads
        net = net.eval().to(memory_format=torch.channels_last)
        self._net = net if closing == 1 else ClosedNet(net, closing, spec.size).eval()
        self._traced: torch.jit.ScriptModule | None = None
        self._single: Any = None

    def _one(self, x: np.ndarray) -> np.ndarray:
        """The costs (1, 1, size, size) of one input (1, C, size, size), in OpenVINO."""
        if self._single is None:
            import openvino as ov

            shape = (1, INPUT_CHANNELS, self.spec.size, self.spec.size)
            with torch.inference_mode(), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # tracing warnings
                model = ov.convert_model(
                    torch.nn.Sequential(self._net, torch.nn.Sigmoid()).eval(),
                    example_input=torch.zeros(shape),
                )
            model.reshape(list(shape))
            config = {
                "PERFORMANCE_HINT": "LATENCY",
                "INFERENCE_NUM_THREADS": self.threads or 1,
                "INFERENCE_PRECISION_HINT": "f32",
                # pinned, every process's one thread went to the same core: two processes
                # (socialnav sim's workers) ran at half speed (README "Speed")
                "ENABLE_CPU_PINNING": False,
            }
            compiled = ov.Core().compile_model(model, "CPU", config)
            request, out = compiled.create_infer_request(), compiled.outputs[0]
            self._single = lambda a: request.infer({0: a})[out]
        return self._single(x)

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.contiguous(memory_format=torch.channels_last)
        if self._traced is None:
            # freezing a traced graph fuses conv+relu and routes all convs through oneDNN,
            # about 1.4× faster than eager at batch 1 on a 2-core CPU
            with torch.inference_mode(), warnings.catch_warnings():
                # jit is deprecated (DeprecationWarning, FutureWarning in torch ≥ 2.14) but still
                # the fastest CPU path here
                warnings.simplefilter("ignore", DeprecationWarning)
                warnings.simplefilter("ignore", FutureWarning)
                self._traced = torch.jit.freeze(torch.jit.trace(self._net, x[:1]))
        return self._traced(x)

    def predict_grids(self, grids: np.ndarray, batch_size: int = 64) -> np.ndarray:
        """Costs (n, size, size) float32 in [0, 1] for rasterised inputs (n, C, size, size)."""
        grids = np.asarray(grids, dtype=np.float32)
        n, c = self.spec.size, INPUT_CHANNELS
        if grids.ndim != 4 or grids.shape[1:] != (c, n, n):
            msg = f"grids: expected shape (_, {c}, {n}, {n}), got {grids.shape}"
            raise ModelError(msg)
        if len(grids) == 1 and self.runtime == "openvino":
            return np.array(self._one(grids)[:, 0], dtype=np.float32)
        out = np.empty((len(grids), self.spec.size, self.spec.size), dtype=np.float32)
        with torch.inference_mode():
            for i in range(0, len(grids), batch_size):
                x = torch.from_numpy(grids[i : i + batch_size])
                out[i : i + len(x)] = torch.sigmoid(self._forward(x))[:, 0].numpy()
        return out

    def predict(self, people_xy: np.ndarray, goal_xy: np.ndarray | None) -> np.ndarray:
        """Social cost (size, size) float32 in [0, 1] for one scene in the grid frame [m]."""
        return self.predict_grids(rasterize(people_xy, goal_xy, self.spec)[None])[0]

    def predict_scenes(
        self, scenes: Sequence[tuple[np.ndarray, np.ndarray | None]], batch_size: int = 64
    ) -> np.ndarray:
        """Costs (n, size, size) for (people_xy, goal_xy) pairs."""
        grids = (
            np.stack([rasterize(p, g, self.spec) for p, g in scenes])
            if scenes
            else np.zeros((0, INPUT_CHANNELS, self.spec.size, self.spec.size), dtype=np.float32)
        )
        return self.predict_grids(grids, batch_size)


def load_model(
    path: str | Path | None = None,
    threads: int | None = None,
    closing: int = CLOSING,
    runtime: str = "auto",
) -> CostModel:
    """Load weights written by ``save_weights`` (default: the shipped ``sunet`` weights);
    ``threads``, ``closing``, ``runtime``: see ``CostModel``.

    Raises:
        ModelError: missing or unreadable file, unknown architecture, mismatched tensors.
    """
    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not path.is_file():
        msg = f"weights not found: {path}"
        raise ModelError(msg)
    try:
        arch, meta = _read_arch(path)
        state = load_file(str(path))
    except (SafetensorError, OSError, json.JSONDecodeError) as err:
        msg = f"{path}: not a readable safetensors file ({err})"
        raise ModelError(msg) from err
    net = build(arch)
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        msg = f"{path}: weights do not fit architecture {arch!r}: {err}"
        raise ModelError(msg) from err
    return CostModel(net, arch, meta, threads=threads, closing=closing, runtime=runtime)
