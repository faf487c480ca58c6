"""Person detectors: a small protocol and the Ultralytics YOLOv8 backend.

A detector takes an RGB image (H, W, 3) uint8 and returns the people in it as ``Detections``.
Backends are swappable; tests use fakes.

Ultralytics and OpenVINO read their settings from the environment once, when first imported
(whether ultralytics is online, may install packages, talks; whether OpenVINO sends telemetry):
a program that must not go online calls ``stay_offline()`` before anything imports them (the
``socialnav`` command does, first thing). This package never changes the environment itself.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from perception.errors import DeviceError, WeightsError
from perception.weights import default_weights

__all__ = [
    "DEVICES",
    "Detections",
    "Detector",
    "UltralyticsDetector",
    "is_device",
    "resolve_device",
    "stay_offline",
]

PERSON = 0  # COCO class id

#: How a device is named (``--device``, the ``device`` option, ``device=`` arguments).
DEVICES = "cpu, cuda, cuda:N or auto"
_DEVICE = re.compile(r"cpu|auto|cuda(:\d+)?")


@dataclass(frozen=True)
class Detections:
    """People found in one image.

    Attributes:
        boxes: (n, 4) float32 boxes (x1, y1, x2, y2) [px].
        scores: (n,) float32 confidences in [0, 1].
        reach: range from the camera [m] within which this pass finds people reliably (a pass
            at a small image size misses far people: the tracker does not count them missed).
        near: range [m] from which on it does (a full-size pass on the far people's rows
            only, ``perception.band``, leaves the near ones to the small passes).
    """

    boxes: np.ndarray
    scores: np.ndarray
    reach: float = float("inf")
    near: float = 0.0

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float32).reshape(-1, 4)
        scores = np.asarray(self.scores, dtype=np.float32).reshape(-1)
        if len(boxes) != len(scores):
            msg = f"detections: {len(boxes)} boxes but {len(scores)} scores"
            raise ValueError(msg)
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "scores", scores)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32))

    def __len__(self) -> int:
        return len(self.scores)


class Detector(Protocol):
    """Anything that finds people in an RGB image."""

    def detect(self, rgb: np.ndarray) -> Detections: ...


def stay_offline() -> None:
    """Keep ultralytics and OpenVINO from going online, installing packages or printing
    progress.

    Sets ``YOLO_OFFLINE=1``, ``YOLO_AUTOINSTALL=false`` and ``YOLO_VERBOSE=false`` for
    ultralytics, and ``OPENVINO_TELEMETRY_OPTOUT=1``: ``import openvino`` (through its model
    converter) and NNCF otherwise start a thread that sends usage events to Google Analytics
    without asking, on every start of a replay or a live node. Only where unset in
    ``os.environ`` (a value the user set wins). The libraries read them when first imported, so
    call this at the start of a program, before anything imports them (child processes inherit
    them); the detectors never call it.
    """
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "false")
    os.environ.setdefault("YOLO_VERBOSE", "false")
    os.environ.setdefault("OPENVINO_TELEMETRY_OPTOUT", "1")


def is_device(device: object) -> bool:
    """Whether ``device`` names a device: ``cpu``, ``cuda``, ``cuda:N`` or ``auto``."""
    return isinstance(device, str) and _DEVICE.fullmatch(device) is not None


def resolve_device(device: str) -> str:
    """The torch device to run on: ``cpu``, ``cuda`` or ``cuda:N`` as given, checked to exist;
    ``auto``: ``cuda`` when torch sees a CUDA GPU, else ``cpu``.

    Raises:
        ValueError: ``device`` is none of those names.
        DeviceError: a CUDA device is asked for and torch sees none (or fewer).
    """
    if not is_device(device):
        msg = f"device must be {DEVICES}, not {device!r}"
        raise ValueError(msg)
    if device == "cpu":
        return device
    import torch

    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if device == "auto":
        return "cuda" if count else "cpu"
    index = int(device.partition(":")[2] or 0)
    if index >= count:
        seen = f"torch sees {count} CUDA device(s)" if count else "torch sees no CUDA device"
        msg = f"device {device!r}: {seen}; use device cpu or auto (--device cpu)"
        raise DeviceError(msg)
    return device


class UltralyticsDetector:
    """YOLOv8 through ultralytics' PyTorch predictor, person class only.

    Args:
        weights: a local ``.pt`` file; default: the verified ``yolov8n.pt`` (``default_weights``).
        conf: minimum confidence.
        imgsz: inference image size (the long side, a multiple of 32).
        iou: non-maximum suppression threshold.
        device: where the network runs: ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (a CUDA GPU
            when torch sees one); ``resolve_device``.

    Raises:
        WeightsError: the weights file is missing.
        DeviceError: the CUDA device asked for is not there.
    """

    def __init__(
        self,
        weights: str | Path | None = None,
        *,
        conf: float = 0.25,
        imgsz: int = 640,
        iou: float = 0.7,
        device: str = "cpu",
    ) -> None:
        self.device = resolve_device(device)
        path = Path(weights) if weights is not None else default_weights()
        if not path.is_file():
            msg = f"detector weights {path} do not exist"
            raise WeightsError(msg)
        from ultralytics import YOLO

        self.weights, self.precision = path, "fp32"
        self.conf, self.imgsz, self.iou = conf, imgsz, iou
        self._model = YOLO(str(path), task="detect")

    def detect(self, rgb: np.ndarray) -> Detections:
        bgr = np.ascontiguousarray(np.asarray(rgb)[..., ::-1])  # ultralytics takes BGR arrays
        results: Any = self._model.predict(  # a list of Results, one per image
            bgr,
            conf=self.conf,
            iou=self.iou,
            imgsz=self.imgsz,
            classes=[PERSON],
            device=self.device,
            verbose=False,
        )
        result = results[0]
        if result.boxes is None or len(result.boxes) == 0:
            return Detections.empty()
        boxes = result.boxes.cpu()  # on a GPU the tensors are there
        return Detections(boxes.xyxy.numpy(), boxes.conf.numpy())
