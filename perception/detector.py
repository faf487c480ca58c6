"""Person detectors: a small protocol and the Ultralytics YOLOv8 backend.

A detector takes an RGB image (H, W, 3) uint8 and returns the people in it as ``Detections``.
Backends are swappable; tests use fakes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from perception.errors import WeightsError
from perception.weights import default_weights

__all__ = ["Detections", "Detector", "UltralyticsDetector", "offline_ultralytics"]

PERSON = 0  # COCO class id


@dataclass(frozen=True)
class Detections:
    """People found in one image.

    Attributes:
        boxes: (n, 4) float32 boxes (x1, y1, x2, y2) [px].
        scores: (n,) float32 confidences in [0, 1].
        reach: range from the camera [m] within which this pass finds people reliably (a pass
            at a small image size misses far people: the tracker does not count them missed).
    """

    boxes: np.ndarray
    scores: np.ndarray
    reach: float = float("inf")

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


def offline_ultralytics() -> None:
    """Settings that keep ultralytics from downloading or installing anything."""
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "false")
    os.environ.setdefault("YOLO_VERBOSE", "false")


class UltralyticsDetector:
    """YOLOv8 through ultralytics' PyTorch predictor, person class only.

    Args:
        weights: a local ``.pt`` file; default: the verified ``yolov8n.pt`` (``default_weights``).
        conf: minimum confidence.
        imgsz: inference image size (the long side, a multiple of 32).
        iou: non-maximum suppression threshold.
    """

    def __init__(
        self,
        weights: str | Path | None = None,
        *,
        conf: float = 0.25,
        imgsz: int = 640,
        iou: float = 0.7,
    ) -> None:
        offline_ultralytics()
        path = Path(weights) if weights is not None else default_weights()
        if not path.is_file():
            msg = f"detector weights {path} do not exist"
            raise WeightsError(msg)
        from ultralytics import YOLO

        self.weights = path
        self.conf, self.imgsz, self.iou = conf, imgsz, iou
        self._model = YOLO(str(path), task="detect")

    def detect(self, rgb: np.ndarray) -> Detections:
        bgr = np.ascontiguousarray(np.asarray(rgb)[..., ::-1])  # ultralytics takes BGR arrays
        result = self._model.predict(
            bgr,
            conf=self.conf,
            iou=self.iou,
            imgsz=self.imgsz,
            classes=[PERSON],
            device="cpu",
            verbose=False,
        )[0]
        if result.boxes is None or len(result.boxes) == 0:
            return Detections.empty()
        return Detections(result.boxes.xyxy.numpy(), result.boxes.conf.numpy())
