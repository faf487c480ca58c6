"""Detector backends: ultralytics' PyTorch predictor, and OpenVINO / ONNX Runtime exports of the
same weights (faster on a CPU).

An export is made on first use into a user cache folder keyed by the weights' sha256, the
backend and the input size (``$SOCIALNAV_CACHE`` or ``~/.cache/socialnav``), with a message; later
runs load it from there. Exported models run through ultralytics too, so pre- and
post-processing (letterbox, NMS) are identical and only the network's runtime differs.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np

from perception.detector import PERSON, Detections, UltralyticsDetector, offline_ultralytics
from perception.errors import WeightsError
from perception.weights import default_weights, sha256_of

__all__ = ["BACKENDS", "ExportedDetector", "cache_dir", "make_backend"]

BACKENDS = ("pytorch", "openvino", "onnx")
_NEEDS = {"openvino": ("openvino",), "onnx": ("onnxruntime", "onnx")}
_SUFFIX = {"openvino": "_openvino_model", "onnx": ".onnx"}
PREFERENCE = ("openvino", "onnx", "pytorch")  # measured by scripts/bench_perception.py


def cache_dir() -> Path:
    """Where exported models are kept."""
    root = os.environ.get("SOCIALNAV_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "socialnav"


def available(backend: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in _NEEDS.get(backend, ()))


def _input_shape(imgsz: int) -> tuple[int, int]:
    """(height, width) of the network input for 4:3 camera images with long side ``imgsz``."""
    h = round(imgsz * 3 / 4 / 32) * 32
    return (h, imgsz)


class ExportedDetector:
    """YOLOv8 exported to ``backend`` (``openvino`` or ``onnx``) for a fixed 4:3 input size.

    Args:
        backend: ``openvino`` or ``onnx``.
        weights: the ``.pt`` file to export; default: the verified ``yolov8n.pt``.
        imgsz: long side of the input (the short side is 3/4 of it, for 640×480 cameras).
        conf, iou: detection thresholds.
        progress: print a message while exporting.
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
    ) -> None:
        if backend not in _NEEDS:
            msg = f"unknown exported backend {backend!r}; choose from {sorted(_NEEDS)}"
            raise ValueError(msg)
        if not available(backend):
            need = " ".join(_NEEDS[backend])
            msg = f"the {backend} backend needs: pip install {need}"
            raise WeightsError(msg)
        offline_ultralytics()
        src = Path(weights) if weights is not None else default_weights()
        if not src.is_file():
            msg = f"detector weights {src} do not exist"
            raise WeightsError(msg)
        self.backend, self.conf, self.iou = backend, conf, iou
        self.shape = _input_shape(imgsz)
        self.path = self._export(src, progress)
        from ultralytics import YOLO

        self._model = YOLO(str(self.path), task="detect")

    def _export(self, src: Path, progress: bool) -> Path:
        h, w = self.shape
        folder = cache_dir() / f"{src.stem}-{sha256_of(src)[:16]}-{self.backend}-{h}x{w}"
        target = folder / f"{src.stem}{_SUFFIX[self.backend]}"
        if target.exists():
            return target
        if progress:
            print(
                f"exporting {src.name} to {self.backend} at {w}×{h} (once) into {folder} …",
                file=sys.stderr,
            )
        tmp = folder.with_name(folder.name + ".partial")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        shutil.copy2(src, tmp / src.name)
        from ultralytics import YOLO

        fmt = "openvino" if self.backend == "openvino" else "onnx"
        with warnings.catch_warnings():  # torch.jit tracing warnings, harmless for export
            warnings.simplefilter("ignore")
            YOLO(str(tmp / src.name)).export(format=fmt, imgsz=[h, w], dynamic=False, verbose=False)
        (tmp / src.name).unlink()
        shutil.rmtree(folder, ignore_errors=True)
        tmp.rename(folder)
        return target

    def detect(self, rgb: np.ndarray) -> Detections:
        bgr = np.ascontiguousarray(np.asarray(rgb)[..., ::-1])
        result = self._model.predict(
            bgr,
            conf=self.conf,
            iou=self.iou,
            imgsz=list(self.shape),
            classes=[PERSON],
            device="cpu",
            verbose=False,
        )[0]
        if result.boxes is None or len(result.boxes) == 0:
            return Detections.empty()
        return Detections(result.boxes.xyxy.numpy(), result.boxes.conf.numpy())


def make_backend(
    backend: str = "auto",
    weights: str | Path | None = None,
    *,
    imgsz: int = 640,
    conf: float = 0.25,
) -> UltralyticsDetector | ExportedDetector:
    """A detector: ``pytorch``, ``openvino``, ``onnx``, or ``auto`` (the fastest installed)."""
    if backend == "auto":
        backend = next(b for b in PREFERENCE if b == "pytorch" or available(b))
    if backend == "pytorch":
        return UltralyticsDetector(weights, conf=conf, imgsz=imgsz)
    if backend not in BACKENDS:
        msg = f"unknown detector backend {backend!r}; choose from auto, {', '.join(BACKENDS)}"
        raise ValueError(msg)
    return ExportedDetector(backend, weights, imgsz=imgsz, conf=conf)
