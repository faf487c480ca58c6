"""YOLOv8 in INT8 for OpenVINO: post-training quantization with NNCF on recorded frames.

``quantize`` takes the FP32 OpenVINO export (``perception.backends``), collects activation
ranges on calibration images letterboxed at every input size the pipeline uses (640 and 320:
the model keeps its dynamic input), and writes the INT8 model into the export cache beside a
``calibration.json`` that says what it was calibrated on and how it agreed with FP32 on
held-out frames (``gate``). The detection head (box decoding, the distribution focal loss and
the score sigmoid) stays in floating point, as ultralytics' own INT8 export keeps it: quantized,
the scores lose their calibration. So does the stem (the first convolution, on the image
itself): quantized, it cost far, small people a few hundredths of their score (the sample's
queue head, 8.8 m away, fell under the threshold on an AVX2 CPU; README "Speed").

The gate compares INT8 with FP32 box for box on the held-out images: every FP32 person box
(score ≥ ``GATE_SCORE``) must be found by INT8 with IoU ≥ ``GATE_IOU`` in ``GATE_RECALL`` of the
cases. A model that fails it is kept for inspection but ``precision: auto`` does not use it.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from perception.errors import WeightsError

__all__ = [
    "GATE_IOU",
    "GATE_RECALL",
    "GATE_SCORE",
    "RECIPE",
    "Gate",
    "box_agreement",
    "box_iou",
    "quantize",
]

log = logging.getLogger(__name__)

#: FP32 boxes at least this confident are the ones INT8 must find.
GATE_SCORE = 0.5
#: ... with at least this IoU ...
GATE_IOU = 0.5
#: ... in at least this share of the cases.
GATE_RECALL = 0.98


@dataclass(frozen=True)
class Gate:
    """INT8 against FP32 on held-out images, per input size.

    Attributes:
        boxes: FP32 person boxes (score ≥ ``GATE_SCORE``) compared.
        found: of those, found by INT8 with IoU ≥ ``GATE_IOU``.
        median_iou: median IoU of the found ones.
        extra: INT8 boxes (score ≥ ``GATE_SCORE``) matching no FP32 box with score ≥ 0.25.
    """

    boxes: int
    found: int
    median_iou: float
    extra: int

    @property
    def recall(self) -> float:
        return self.found / self.boxes if self.boxes else 1.0

    @property
    def passed(self) -> bool:
        return self.recall >= GATE_RECALL


def box_agreement(reference: Sequence[Any], other: Sequence[Any]) -> Gate:
    """How ``other``'s detections agree with ``reference``'s, image by image (``Detections``)."""
    found = total = extra = 0
    ious: list[float] = []
    for ref, det in zip(reference, other, strict=True):
        want = ref.boxes[ref.scores >= GATE_SCORE]
        total += len(want)
        if len(want) and len(det):
            m = box_iou(want, det.boxes)
            best = m.max(axis=1)
            found += int(np.sum(best >= GATE_IOU))
            ious += best[best >= GATE_IOU].tolist()
        confident = det.boxes[det.scores >= GATE_SCORE]
        if len(confident):
            any_ref = ref.boxes
            if len(any_ref) == 0:
                extra += len(confident)
            else:
                extra += int(np.sum(box_iou(confident, any_ref).max(axis=1) < GATE_IOU))
    return Gate(total, found, float(np.median(ious)) if ious else 0.0, extra)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) IoU of xyxy boxes (0 where both are empty)."""
    x1 = np.maximum(a[:, None, 0], b[None, :, 0])
    y1 = np.maximum(a[:, None, 1], b[None, :, 1])
    x2 = np.minimum(a[:, None, 2], b[None, :, 2])
    y2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


#: What the quantization recipe is; a cached INT8 model made by another is made again.
#: 1: the head in floating point; 2: the stem too.
RECIPE = 2


def _float_scope(model: Any) -> Any:
    """The ops NNCF leaves in floating point: the stem, the detection head and every Sigmoid."""
    import nncf

    ops = model.get_ordered_ops()
    sigmoids = [op.get_friendly_name() for op in ops if op.get_type_name() == "Sigmoid"]
    if not sigmoids:
        msg = "the exported model has no Sigmoid: not a YOLOv8 detection export"
        raise WeightsError(msg)
    head = sigmoids[-1].split("/", 1)[0]  # e.g. __module.model.22
    stem = head.rsplit(".", 1)[0] + ".0"  # __module.model.0: Conv, BatchNorm folded, SiLU
    names = [
        op.get_friendly_name()
        for op in ops
        if op.get_type_name() == "Sigmoid"
        or op.get_friendly_name().startswith((f"{head}/", f"{head}.dfl", f"{stem}/", f"{stem}."))
    ]
    return nncf.IgnoredScope(names=names)


def quantize(
    fp32: Any,
    int8_folder: Path,
    calibration: Iterable[np.ndarray],
    held_out: Sequence[np.ndarray],
    *,
    source: str,
    sizes: Sequence[int] = (640, 320),
) -> dict[int, Gate]:
    """Quantize the FP32 exported detector ``fp32`` (a ``perception.backends.ExportedDetector``
    with ``backend="openvino"``) into ``int8_folder`` (replaced whole, atomically).

    Args:
        fp32: the FP32 detector (its letterbox and its model file are used).
        int8_folder: where the INT8 model and ``calibration.json`` go.
        calibration: RGB images (H, W, 3) uint8 to collect activation ranges on.
        held_out: RGB images, not among ``calibration``, for the gate.
        source: what the images are (recorded in ``calibration.json``).
        sizes: input sizes (long side) the calibration images are letterboxed to.

    Returns:
        The gate per input size (also in ``calibration.json``; ``passed`` when every size
        passes).

    Raises:
        WeightsError: NNCF is not installed, or the model is not a YOLOv8 export.
    """
    try:
        import nncf
        import openvino as ov
    except ImportError as err:
        msg = f"INT8 quantization needs nncf and openvino: pip install nncf ({err})"
        raise WeightsError(msg) from err
    from perception.backends import ExportedDetector, network_input

    images = list(calibration)
    if not images or not held_out:
        msg = "quantize: no calibration or no held-out images"
        raise WeightsError(msg)
    t0 = time.perf_counter()
    data = [network_input(fp32.letterbox(img, size)[0]) for img in images for size in sizes]
    core = ov.Core()
    model = core.read_model(fp32.model_file)
    logging.getLogger("nncf").setLevel(logging.WARNING)  # one line per op otherwise
    quantized = nncf.quantize(
        model,
        nncf.Dataset(data),
        preset=nncf.QuantizationPreset.MIXED,
        ignored_scope=_float_scope(model),
        subset_size=len(data),
        # the full bias correction, not the fast one: its boxes are closer to FP32's (held-out
        # median IoU at 640: 0.988 against 0.984; README "Speed")
        fast_bias_correction=False,
    )
    tmp = int8_folder.with_name(int8_folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    ov.save_model(quantized, str(tmp / fp32.model_file.name))
    seconds = time.perf_counter() - t0
    gates = {}
    for size in sizes:
        ref = ExportedDetector("openvino", fp32.weights, imgsz=size, conf=fp32.conf)
        q = ExportedDetector(
            "openvino",
            fp32.weights,
            imgsz=size,
            conf=fp32.conf,
            model_file=tmp / fp32.model_file.name,
        )
        gates[size] = box_agreement(
            [ref.detect(i) for i in held_out], [q.detect(i) for i in held_out]
        )
    record = {
        "source": source,
        "recipe": RECIPE,
        "calibration_images": len(images),
        "held_out_images": len(held_out),
        "sizes": list(sizes),
        "nncf": nncf.__version__,
        "openvino": ov.__version__,
        "seconds": round(seconds, 1),
        "gate": {
            "rule": f"FP32 boxes with score ≥ {GATE_SCORE} found with IoU ≥ {GATE_IOU} "
            f"in ≥ {GATE_RECALL:.0%}",
            "passed": all(g.passed for g in gates.values()),
            **{str(s): asdict(g) | {"recall": round(g.recall, 4)} for s, g in gates.items()},
        },
    }
    (tmp / "calibration.json").write_text(json.dumps(record, indent=2) + "\n")
    shutil.rmtree(int8_folder, ignore_errors=True)
    tmp.rename(int8_folder)
    return gates
