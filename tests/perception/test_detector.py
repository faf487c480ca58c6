import ast
import os
import re
import subprocess
import sys

import cv2
import numpy as np
import pytest

from perception import backends
from perception.backends import (
    AlternatingDetector,
    ExportedDetector,
    letterbox_params,
    make_backend,
)
from perception.detector import (
    Detections,
    UltralyticsDetector,
    is_device,
    resolve_device,
    stay_offline,
)
from perception.errors import DeviceError, WeightsError
from perception.weights import YOLOV8N_SHA256, default_weights, sha256_of
from sampleworld.sprites import asset_path


def _rgb(name):
    return cv2.cvtColor(cv2.imread(str(asset_path(name))), cv2.COLOR_BGR2RGB)


@pytest.fixture(scope="module")
def pytorch():
    return UltralyticsDetector(conf=0.25)


def iou(a, b):
    x1, y1 = np.maximum(a[:, None, :2], b[None, :, :2]).transpose(2, 0, 1)
    x2, y2 = np.minimum(a[:, None, 2:], b[None, :, 2:]).transpose(2, 0, 1)
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area = lambda r: (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])  # noqa: E731
    return inter / (area(a)[:, None] + area(b)[None] - inter)


def test_default_weights_are_the_official_yolov8n():
    path = default_weights()
    assert path.name == "yolov8n.pt" and path.stat().st_size == 6_549_796
    assert sha256_of(path) == YOLOV8N_SHA256


def test_missing_user_weights_are_a_clear_error(tmp_path):
    with pytest.raises(WeightsError, match="do not exist"):
        UltralyticsDetector(tmp_path / "nope.pt")


def test_yolov8n_finds_the_four_persons_of_bus_jpg(pytorch):
    det = pytorch.detect(_rgb("bus.jpg"))
    assert len(det) == 4
    assert det.boxes.shape == (4, 4) and np.all(det.boxes[:, 2] > det.boxes[:, 0])
    assert len(pytorch.detect(_rgb("zidane.jpg"))) == 2


def test_detections_record_validates():
    with pytest.raises(ValueError, match="3 boxes but 2 scores"):
        Detections(np.zeros((3, 4)), np.zeros(2))
    assert len(Detections.empty()) == 0


def test_letterbox_is_ultralytics_minimum_rectangle():
    # 640×480 at 320: scale 1/2 → 240×320, padded 8 px above and below to 256×320
    assert letterbox_params((480, 640), 320) == (0.5, (240, 320), (8, 0), (256, 320))
    # bus.jpg (810 wide, 1080 high) at 320: 320×240, padded 8 px left and right to 320×256
    r, size, pad, shape = letterbox_params((1080, 810), 320)
    assert (size, pad, shape) == ((320, 240), (0, 8), (320, 256)) and r == pytest.approx(320 / 1080)
    # zidane.jpg (1280×720) at 640: 360×640, padded 12 px above and below to 384×640
    assert letterbox_params((720, 1280), 640) == (0.5, (360, 640), (12, 0), (384, 640))


@pytest.mark.parametrize("imgsz", [640, 320])
def test_openvino_export_matches_pytorch(export_cache, sample_bag, imgsz):
    from bags.reader import Recording

    pytorch = UltralyticsDetector(conf=0.25, imgsz=imgsz)
    ov = make_backend("openvino", conf=0.25, imgsz=imgsz)
    assert isinstance(ov, ExportedDetector)
    assert export_cache in ov.path.parents  # exported into the user cache, keyed by the hash
    assert YOLOV8N_SHA256[:16] in str(ov.path)
    with Recording([sample_bag]) as rec:
        frames = [f.rgbd.rgb for k, f in enumerate(rec.frames()) if k % 40 == 20]
    compared = 0
    for img in [_rgb("bus.jpg"), _rgb("zidane.jpg"), *frames]:  # 3:4, 16:9 and 4:3 images
        a, b = pytorch.detect(img), ov.detect(img)
        strong = a.boxes[a.scores >= 0.5]
        if len(strong) == 0:
            continue
        assert len(b)
        assert iou(strong, b.boxes).max(axis=1).min() >= 0.9
        compared += 1
    assert compared >= 5
    # one export serves every image size, and a second detector reuses it
    assert make_backend("openvino", imgsz=320 if imgsz == 640 else 640).path == ov.path


class _Fixed:
    def __init__(self, n):
        self.n, self.calls = n, 0

    def detect(self, rgb):
        self.calls += 1
        return Detections(np.tile([0.0, 0.0, 1.0, 1.0], (self.n, 1)), np.full(self.n, 0.5))


def test_alternating_detector_runs_the_full_size_every_nth_frame():
    full, fast = _Fixed(2), _Fixed(1)
    det = AlternatingDetector(full, fast, every=3)
    counts = [len(det.detect(np.zeros((4, 4, 3), np.uint8))) for _ in range(7)]
    assert counts == [2, 1, 1, 2, 1, 1, 2]  # frames 0, 3 and 6 at the full size
    assert (full.calls, fast.calls) == (3, 4)
    with pytest.raises(ValueError, match="every N ≥ 1 frames, not 0"):
        AlternatingDetector(full, fast, every=0)
    # make_backend builds one only when asked to alternate
    assert isinstance(make_backend("pytorch"), UltralyticsDetector)
    both = make_backend("pytorch", imgsz=640, fast_imgsz=320, full_every=2)
    assert isinstance(both, AlternatingDetector) and both.fast.imgsz == 320


@pytest.fixture
def one_gpu(monkeypatch):
    """torch sees one CUDA device (nothing runs on it)."""
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)


def test_device_names_and_auto(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("cpu") == "cpu"
    assert resolve_device("auto") == "cpu"
    for bad in ("gpu", "cuda:", "CPU", "cuda:x", ""):
        assert not is_device(bad)
        with pytest.raises(ValueError, match=re.escape(f"cpu, cuda, cuda:N or auto, not {bad!r}")):
            resolve_device(bad)
    with pytest.raises(DeviceError, match="'cuda': torch sees no CUDA device; use device cpu"):
        resolve_device("cuda")


def test_devices_with_a_gpu(one_gpu):
    assert [resolve_device(d) for d in ("auto", "cuda", "cuda:0", "cpu")] == [
        "cuda",
        "cuda",
        "cuda:0",
        "cpu",
    ]
    with pytest.raises(DeviceError, match=r"'cuda:1': torch sees 1 CUDA device\(s\)"):
        resolve_device("cuda:1")


def test_auto_backend_on_a_gpu_is_pytorch(one_gpu):
    det = make_backend("auto", device="auto")  # loading the weights touches no GPU
    assert isinstance(det, UltralyticsDetector) and det.device == "cuda"
    both = make_backend("auto", fast_imgsz=320, full_every=2, device="cuda:0")
    assert isinstance(both, AlternatingDetector)
    assert both.full.device == both.fast.device == "cuda:0"
    with pytest.raises(DeviceError, match="the openvino backend runs on the CPU only"):
        make_backend("openvino", device="cuda")


def test_missing_onnx_runtime_names_the_extra(monkeypatch):
    monkeypatch.setattr(backends, "available", lambda backend: False)
    with pytest.raises(WeightsError, match=re.escape("pip install 'socialnav[onnx]'")):
        make_backend("onnx")


def _threads_after_import(env: dict[str, str]) -> list[str]:
    code = (
        "from perception.detector import stay_offline; stay_offline(); "
        "import threading, openvino; print([t.name for t in threading.enumerate()])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return ast.literal_eval(out.stdout.strip().splitlines()[-1])


def test_stay_offline_keeps_openvino_from_sending_telemetry():
    # OpenVINO's converter sends nothing where it sees a CI job (CI=true, as .ci/run sets it):
    # without those markers, so that only stay_offline keeps its sender thread from starting
    hide = {"OPENVINO_TELEMETRY_OPTOUT", "CI", "TF_BUILD", "JENKINS_URL"}
    env = {k: v for k, v in os.environ.items() if k not in hide}
    assert _threads_after_import(env) == ["MainThread"]


def test_stay_offline_keeps_what_the_user_set(monkeypatch):
    monkeypatch.setenv("OPENVINO_TELEMETRY_OPTOUT", "0")
    monkeypatch.setenv("YOLO_VERBOSE", "true")
    monkeypatch.delenv("YOLO_OFFLINE", raising=False)
    stay_offline()
    assert os.environ["OPENVINO_TELEMETRY_OPTOUT"] == "0"
    assert os.environ["YOLO_VERBOSE"] == "true"
    assert os.environ["YOLO_OFFLINE"] == "1"


def test_detectors_leave_the_environment_alone(monkeypatch):
    for name in ("YOLO_OFFLINE", "YOLO_AUTOINSTALL", "YOLO_VERBOSE", "OPENVINO_TELEMETRY_OPTOUT"):
        monkeypatch.delenv(name, raising=False)
    # ultralytics' (and torch's) first import sets thread and logging variables of its own, and
    # its YOLO() sets CUBLAS_WORKSPACE_CONFIG for every model it makes: import it first and leave
    # that one out, so that the test sees the detector alone whatever ran before it
    import ultralytics  # noqa: F401

    before = dict(os.environ)
    UltralyticsDetector(conf=0.25)
    after = dict(os.environ)
    after.pop("CUBLAS_WORKSPACE_CONFIG", None)
    before.pop("CUBLAS_WORKSPACE_CONFIG", None)
    assert after == before
