"""Detector backends: ultralytics' PyTorch predictor, and OpenVINO / ONNX Runtime exports of the
same weights (faster on a CPU).

An export is made on first use into a user cache folder keyed by the weights' sha256, the
backend and the input size (``$SOCIALNAV_CACHE`` or ``~/.cache/socialnav``), with a message; later
runs load it from there. The exported network runs in its own runtime with ultralytics'
pre- and post-processing done here (letterbox with grey padding, person scores, NMS), without
ultralytics' predictor and its per-call overhead.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from perception.detector import (
    PERSON,
    Detections,
    Detector,
    UltralyticsDetector,
    resolve_device,
)
from perception.errors import DeviceError, WeightsError
from perception.weights import default_weights, sha256_of

__all__ = [
    "BACKENDS",
    "AlternatingDetector",
    "ExportedDetector",
    "cache_dir",
    "letterbox_params",
    "make_backend",
]

BACKENDS = ("pytorch", "openvino", "onnx")
_NEEDS = {"openvino": ("openvino",), "onnx": ("onnxruntime", "onnx")}
_INSTALL = {"openvino": "pip install openvino", "onnx": "pip install 'socialnav[onnx]'"}
_SUFFIX = {"openvino": "_openvino_model", "onnx": ".onnx"}
PREFERENCE = ("openvino", "onnx", "pytorch")  # on a CPU; measured by scripts/bench_perception.py


def cache_dir() -> Path:
    """Where exported models are kept."""
    root = os.environ.get("SOCIALNAV_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "socialnav"


def available(backend: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in _NEEDS.get(backend, ()))


def letterbox_params(
    shape: tuple[int, int], imgsz: int, stride: int = 32
) -> tuple[float, tuple[int, int], tuple[int, int], tuple[int, int]]:
    """Ultralytics' minimum-rectangle letterbox of an image of ``shape`` (h, w) for ``imgsz``.

    Returns:
        the scale, the scaled size (h, w), the padding before it (top, left) and the input size
        (h, w): the scaled image padded on both sides up to the next multiple of ``stride``.
    """
    h, w = shape
    r = min(imgsz / h, imgsz / w)
    nh, nw = max(round(h * r), 1), max(round(w * r), 1)
    dh, dw = ((imgsz - nh) % stride) / 2, ((imgsz - nw) % stride) / 2
    top, left = round(dh - 0.1), round(dw - 0.1)
    return r, (nh, nw), (top, left), (nh + top + round(dh + 0.1), nw + left + round(dw + 0.1))


class ExportedDetector:
    """YOLOv8 exported to ``backend`` (``openvino`` or ``onnx``) with dynamic input size.

    Each image is letterboxed to the smallest stride-32 rectangle around its scaled size, as
    ultralytics' predictor does, so boxes match the PyTorch backend for any aspect ratio; the
    OpenVINO network is compiled once per input shape (a camera has one).

    Args:
        backend: ``openvino`` or ``onnx``.
        weights: the ``.pt`` file to export; default: the verified ``yolov8n.pt``.
        imgsz: long side of the network input.
        conf, iou: detection thresholds.
        progress: print a message while exporting.
        device: ``cpu``; ``cuda``, ``cuda:N`` or ``auto`` (a CUDA GPU when torch sees one) only
            with ``onnx`` and an ONNX Runtime built for CUDA (``onnxruntime-gpu``): OpenVINO
            does not run on NVIDIA GPUs.

    Raises:
        WeightsError: the runtime is not installed or the weights file is missing.
        DeviceError: the runtime cannot use the CUDA device asked for.
    """

    def __init__(
        self,
        backend: str,
        weights: str | Path | None = None,
        *,
        imgsz: int = 640,
        conf: float = 0.25,
        iou: float = 0.7,
        progress: bool = True,
        device: str = "cpu",
    ) -> None:
        if backend not in _NEEDS:
            msg = f"unknown exported backend {backend!r}; choose from {sorted(_NEEDS)}"
            raise ValueError(msg)
        if not available(backend):
            need = ", ".join(_NEEDS[backend])
            msg = f"the {backend} backend needs {need}, not installed: {_INSTALL[backend]}"
            raise WeightsError(msg)
        if imgsz <= 0 or imgsz % 32:
            msg = f"image size must be a positive multiple of 32, not {imgsz}"
            raise ValueError(msg)
        self.device = resolve_device(device)
        if self.device != "cpu" and backend == "openvino":
            msg = (
                f"device {device!r}: the openvino backend runs on the CPU only; on a CUDA GPU "
                "use the pytorch backend (--detector pytorch or auto)"
            )
            raise DeviceError(msg)
        src = Path(weights) if weights is not None else default_weights()
        if not src.is_file():
            msg = f"detector weights {src} do not exist"
            raise WeightsError(msg)
        self.backend, self.imgsz, self.conf, self.iou = backend, imgsz, conf, iou
        self.path = self._export(src, progress)
        self._runs: dict[tuple[int, int], Callable[[np.ndarray], np.ndarray]] = {}
        if backend == "onnx":
            self._session = _onnx_session(self.path, self.device)

    def _export(self, src: Path, progress: bool) -> Path:
        folder = cache_dir() / f"{src.stem}-{sha256_of(src)[:16]}-{self.backend}-dynamic"
        target = folder / f"{src.stem}{_SUFFIX[self.backend]}"
        if target.exists():
            return target
        if progress:
            print(f"exporting {src.name} to {self.backend} (once) into {folder} …", file=sys.stderr)
        tmp = folder.with_name(folder.name + ".partial")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        shutil.copy2(src, tmp / src.name)
        from ultralytics import YOLO

        fmt = "openvino" if self.backend == "openvino" else "onnx"
        with warnings.catch_warnings():  # torch.jit tracing warnings, harmless for export
            warnings.simplefilter("ignore")
            # on the CPU wherever it runs later: the same file for every machine
            YOLO(str(tmp / src.name)).export(
                format=fmt, imgsz=self.imgsz, dynamic=True, device="cpu", verbose=False
            )
        (tmp / src.name).unlink()
        shutil.rmtree(folder, ignore_errors=True)
        tmp.rename(folder)
        return target

    def _runner(self, shape: tuple[int, int]) -> Callable[[np.ndarray], np.ndarray]:
        """The network for inputs of ``shape`` (h, w): OpenVINO compiled for it, or ONNX."""
        run = self._runs.get(shape)
        if run is not None:
            return run
        if self.backend == "onnx":
            name = self._session.get_inputs()[0].name
            run = lambda x: self._session.run(None, {name: x})[0]  # noqa: E731
        else:
            import openvino as ov

            core = ov.Core()
            model = core.read_model(next(self.path.glob("*.xml")))
            model.reshape([1, 3, *shape])
            compiled = core.compile_model(model, "CPU", {"PERFORMANCE_HINT": "LATENCY"})
            request, out = compiled.create_infer_request(), compiled.outputs[0]
            run = lambda x: request.infer({0: x})[out]  # noqa: E731
        self._runs[shape] = run
        return run

    def _letterbox(self, rgb: np.ndarray) -> tuple[np.ndarray, float, tuple[int, int]]:
        """The image scaled and padded with grey (as ultralytics does); scale and (left, top)."""
        import cv2

        r, (nh, nw), (top, left), (H, W) = letterbox_params(rgb.shape[:2], self.imgsz)
        img = rgb if (nh, nw) == rgb.shape[:2] else cv2.resize(rgb, (nw, nh))
        canvas = np.full((H, W, 3), 114, np.uint8)
        canvas[top : top + nh, left : left + nw] = img
        x = np.ascontiguousarray(canvas.transpose(2, 0, 1)[None], dtype=np.float32) / 255.0
        return x, r, (left, top)

    def detect(self, rgb: np.ndarray) -> Detections:
        """Letterbox, run the exported network, keep persons, non-maximum suppression."""
        import cv2

        x, r, (left, top) = self._letterbox(np.asarray(rgb))
        pred = self._runner(x.shape[2:])(x)[0]  # (4 + 80, anchors): cx, cy, w, h, class scores
        scores = pred[4 + PERSON]
        keep = scores >= self.conf
        if not np.any(keep):
            return Detections.empty()
        cx, cy, bw, bh = pred[:4, keep]
        boxes = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], axis=1)
        scores = scores[keep]
        # NMS as ultralytics does it: class-wise IoU suppression, best first
        idx = cv2.dnn.NMSBoxes(
            np.column_stack([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]]).tolist(),
            scores.tolist(),
            self.conf,
            self.iou,
        )
        kept = np.asarray(idx, dtype=int).reshape(-1)
        boxes = (boxes[kept] - [left, top, left, top]) / r
        h, w = np.asarray(rgb).shape[:2]
        boxes = np.clip(boxes, 0, [w, h, w, h])
        return Detections(boxes, scores[kept])


def _onnx_session(path: Path, device: str) -> Any:
    """An ONNX Runtime session on the CPU, or on CUDA device ``device`` (``cuda``, ``cuda:N``)."""
    import onnxruntime as ort

    if device == "cpu":
        return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    if "CUDAExecutionProvider" not in ort.get_available_providers():
        msg = (
            f"device {device!r}: this ONNX Runtime has no CUDA support; install onnxruntime-gpu "
            "in place of onnxruntime, or use the pytorch backend (--detector pytorch)"
        )
        raise DeviceError(msg)
    cuda = ("CUDAExecutionProvider", {"device_id": int(device.partition(":")[2] or 0)})
    return ort.InferenceSession(str(path), providers=[cuda, "CPUExecutionProvider"])


class AlternatingDetector:
    """Detection on every frame at two image sizes: ``full`` on every ``every``-th image (the
    first included), ``fast`` on the others.

    The small size finds near people at a fraction of the cost; the full size, now and then,
    finds the far ones, whom the tracker carries in between: the fast passes say that they
    reach only ``fast_reach`` metres (``Detections.reach``).

    Args:
        full, fast: the detectors.
        every: the full one runs on every ``every``-th frame.
        fast_reach: range [m] within which ``fast`` finds people reliably (at 320 px, 100 %
            recall within 6 m on the sample recording: scripts/bench_perception.py).
    """

    def __init__(self, full: Detector, fast: Detector, every: int, fast_reach: float = 6.0) -> None:
        if every < 1:
            msg = f"the full image size must come every N ≥ 1 frames, not {every}"
            raise ValueError(msg)
        self.full, self.fast, self.every, self.fast_reach = full, fast, every, fast_reach
        self._count = 0

    def detect(self, rgb: np.ndarray) -> Detections:
        k, self._count = self._count, self._count + 1
        if k % self.every == 0:
            return self.full.detect(rgb)
        det = self.fast.detect(rgb)
        return Detections(det.boxes, det.scores, min(det.reach, self.fast_reach))


def make_backend(
    backend: str = "auto",
    weights: str | Path | None = None,
    *,
    imgsz: int = 640,
    conf: float = 0.25,
    fast_imgsz: int | None = None,
    full_every: int = 1,
    device: str = "cpu",
) -> Detector:
    """A detector: ``pytorch``, ``openvino``, ``onnx``, or ``auto`` (the fastest installed for
    ``device``); with ``fast_imgsz`` and ``full_every`` > 1, an ``AlternatingDetector`` that runs
    ``imgsz`` on every ``full_every``-th frame and ``fast_imgsz`` on the others.

    Args:
        device: ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (a CUDA GPU when torch sees one). On
            a GPU ``auto`` picks the pytorch backend (OpenVINO runs on the CPU only; on the CPU
            the exported networks are faster).

    Raises:
        ValueError: an unknown backend or device name.
        WeightsError, DeviceError: see ``UltralyticsDetector`` and ``ExportedDetector``.
    """
    device = resolve_device(device)
    if fast_imgsz is not None and full_every > 1:
        return AlternatingDetector(
            make_backend(backend, weights, imgsz=imgsz, conf=conf, device=device),
            make_backend(backend, weights, imgsz=fast_imgsz, conf=conf, device=device),
            full_every,
        )
    if backend == "auto":
        preference = PREFERENCE if device == "cpu" else ("pytorch",)
        backend = next(b for b in preference if b == "pytorch" or available(b))
    if backend == "pytorch":
        return UltralyticsDetector(weights, conf=conf, imgsz=imgsz, device=device)
    if backend not in BACKENDS:
        msg = f"unknown detector backend {backend!r}; choose from auto, {', '.join(BACKENDS)}"
        raise ValueError(msg)
    return ExportedDetector(backend, weights, imgsz=imgsz, conf=conf, device=device)
