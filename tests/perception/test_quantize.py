"""The INT8 detector: the gate's arithmetic, a real NNCF quantization, and how precision is
chosen."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.backends import (
    ExportedDetector,
    ensure_int8,
    int8_folder,
    make_backend,
    resolve_precision,
)
from perception.detector import Detections
from perception.errors import WeightsError
from perception.quantize import box_agreement
from perception.weights import default_weights


def test_box_agreement_hand_computed():
    ref = Detections(
        np.array([[0, 0, 10, 10], [20, 20, 30, 30], [50, 50, 60, 60]]), np.array([0.9, 0.6, 0.3])
    )
    other = Detections(np.array([[0, 0, 10, 11], [100, 100, 110, 110]]), np.array([0.8, 0.7]))
    g = box_agreement([ref], [other])
    # the two confident boxes: the first found (IoU 100/110), the second not; the 0.3 one does
    # not count; the far box matches nothing
    assert (g.boxes, g.found, g.extra) == (2, 1, 1)
    assert g.median_iou == pytest.approx(100 / 110)
    assert g.recall == 0.5 and not g.passed
    assert box_agreement([ref], [ref]).passed
    empty = box_agreement([Detections.empty()], [Detections.empty()])
    assert (empty.boxes, empty.recall, empty.passed) == (0, 1.0, True)


@contextmanager
def _gate_failed(record: Path) -> Iterator[None]:
    """``calibration.json`` saying the gate failed, for the block; then as it was."""
    text = record.read_text()
    doc = json.loads(text)
    doc["gate"]["passed"] = False
    try:
        record.write_text(json.dumps(doc))
        yield
    finally:
        record.write_text(text)


def _photo(name: str) -> np.ndarray:
    from sampleworld.sprites import asset_path

    return cv2.cvtColor(cv2.imread(str(asset_path(name))), cv2.COLOR_BGR2RGB)


@pytest.fixture(scope="module")
def int8(export_cache, sample_bag):
    """A real quantization on a few frames of the sample recording, into the test cache."""
    from bags.reader import Recording

    with Recording([sample_bag]) as rec:
        frames = [f.rgbd.rgb for k, f in zip(range(40), rec.frames(), strict=False) if k % 8 == 0]
    held_out = [_photo("bus.jpg"), _photo("zidane.jpg")]
    return ensure_int8(lambda: (frames, held_out, "five sample frames"), progress=False)


def test_quantized_detector_agrees_with_fp32_and_records_its_gate(int8):
    assert int8 == int8_folder(default_weights())
    record = json.loads((int8 / "calibration.json").read_text())
    assert record["source"] == "five sample frames"
    assert (record["calibration_images"], record["held_out_images"]) == (5, 2)
    assert record["sizes"] == [640, 320]
    for size in ("640", "320"):
        g = record["gate"][size]
        assert g["boxes"] >= 4 and g["found"] == g["boxes"]  # bus.jpg's people, zidane's two
        assert g["median_iou"] > 0.9
    assert record["gate"]["passed"]
    fp32 = ExportedDetector("openvino", imgsz=640)
    q = ExportedDetector("openvino", imgsz=640, precision="int8")
    assert q.model_file.parent == int8 and q.model_file.is_file()
    a, b = fp32.detect(_photo("bus.jpg")), q.detect(_photo("bus.jpg"))
    assert box_agreement([a], [b]).passed
    # a second call finds it cached
    assert ensure_int8(lambda: pytest.fail("quantized again"), progress=False) == int8


def test_int8_keeps_the_stem_and_the_head_in_float(int8):
    import openvino as ov

    from perception.quantize import RECIPE

    assert json.loads((int8 / "calibration.json").read_text())["recipe"] == RECIPE == 2
    ops = ov.Core().read_model(int8 / "yolov8n.xml").get_ordered_ops()
    convs = [op for op in ops if op.get_type_name() == "Convolution"]

    def weights(op) -> str:  # float weights: a Constant; INT8 ones: dequantized (Multiply)
        return op.input_value(1).get_node().get_type_name()

    names = [c.get_friendly_name() for c in convs]
    assert names[0].startswith("__module.model.0.")  # the stem
    dfl = [i for i, n in enumerate(names) if n.startswith("__module.model.22.dfl")]
    assert len(dfl) == 1  # the box decoding's one convolution (fixed weights 0..15)
    assert [weights(convs[i]) for i in (0, dfl[0])] == ["Constant", "Constant"]
    rest = [c for i, c in enumerate(convs) if i not in (0, dfl[0])]
    assert len(rest) == 62 and all(weights(c) == "Multiply" for c in rest)


def test_int8_of_an_older_recipe_is_made_again(int8):
    from perception.backends import int8_current, int8_status

    record = int8 / "calibration.json"
    text = record.read_text()
    old = json.loads(text)
    del old["recipe"]  # recipe 1 wrote none

    class CalledError(Exception):
        pass

    def calibration():
        raise CalledError

    try:
        record.write_text(json.dumps(old))
        assert not int8_current(int8)
        assert int8_status() == (
            False,
            f"the INT8 model was made by an older recipe ({record})",
        )
        with pytest.raises(CalledError):
            ensure_int8(calibration, progress=False)
    finally:
        record.write_text(text)
    assert int8_current(int8) and int8_status() == (True, "gate passed")


def test_auto_takes_int8_only_after_a_passed_gate(int8, monkeypatch):
    import perception.backends as backends

    monkeypatch.setattr(backends, "cpu_runs_int8", lambda: True)
    assert resolve_precision("auto", "openvino")[0] == "int8"
    both = make_backend("openvino", imgsz=640, fast_imgsz=320, full_every=2, precision="auto")
    assert (both.precision, both.full.precision, both.fast.precision) == ("int8",) * 3
    record = int8 / "calibration.json"
    with _gate_failed(record):
        assert resolve_precision("auto", "openvino") == (
            "fp32",
            f"the INT8 model failed its gate against FP32 ({record})",
        )
        assert resolve_precision("int8", "openvino")[0] == "int8"  # asked for: as asked
    monkeypatch.setattr(backends, "cpu_runs_int8", lambda: False)
    assert resolve_precision("auto", "openvino") == ("fp32", "OpenVINO runs no INT8 on this CPU")


def test_precision_errors(export_cache, tmp_path, monkeypatch):
    monkeypatch.setenv("SOCIALNAV_CACHE", str(tmp_path))  # no INT8 model here
    assert resolve_precision("auto", "pytorch") == ("fp32", "the pytorch backend runs FP32")
    assert resolve_precision("fp32", "openvino") == ("fp32", "asked for")
    with pytest.raises(ValueError, match="precision must be one of auto, fp32, int8, not 'fp16'"):
        resolve_precision("fp16", "openvino")
    with pytest.raises(ValueError, match="INT8 detector runs on OpenVINO only, not onnx"):
        resolve_precision("int8", "onnx")
    with pytest.raises(WeightsError, match="make it with `socialnav quantize`"):
        ExportedDetector("openvino", precision="int8", progress=False)


def test_quantize_command_reports_the_gate(int8, capsys):
    from socialnav.cli import main

    assert main(["quantize"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{int8} exists (pass --force to quantize again)"
    assert out[1] == f"INT8 detector: {int8}"
    assert out[2] == "calibrated on 5 images of five sample frames"
    assert out[3].startswith("  640: ") and out[4].startswith("  320: ")
    assert out[-1] == "gate (FP32 boxes with score ≥ 0.5 found with IoU ≥ 0.5 in ≥ 98%): passed"
    with _gate_failed(int8 / "calibration.json"):
        assert main(["quantize"]) == 1
        assert capsys.readouterr().out.splitlines()[-1].endswith(": FAILED")
