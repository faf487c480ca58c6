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
import logging
import os
import shutil
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from calib.camera import CameraModel
from calib.transform import Transform
from perception.band import far_rows
from perception.detector import (
    PERSON,
    Detections,
    Detector,
    UltralyticsDetector,
    resolve_device,
)
from perception.errors import DetectorOptionError, DeviceError, WeightsError
from perception.weights import default_weights, sha256_of

_log = logging.getLogger(__name__)

#: Held while a thread makes an OpenVINO infer request's first numpy array (``_runner``).
_FIRST_ARRAY = threading.Lock()

__all__ = [
    "BACKENDS",
    "PRECISIONS",
    "AlternatingDetector",
    "Calibration",
    "ExportedDetector",
    "cache_dir",
    "ensure_int8",
    "int8_current",
    "int8_folder",
    "int8_status",
    "letterbox_params",
    "make_backend",
    "openvino_config",
    "resolve_precision",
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
        precision: str = "fp32",
        threads: int | None = None,
        streams: int = 1,
        model_file: Path | None = None,
    ) -> None:
        if precision not in ("fp32", "int8"):
            msg = f"precision must be fp32 or int8 here (auto is make_backend's), not {precision!r}"
            raise DetectorOptionError(msg)
        if precision == "int8" and backend != "openvino":
            msg = f"the INT8 detector runs on OpenVINO only, not {backend}"
            raise DetectorOptionError(msg)
        if backend not in _NEEDS:
            msg = f"unknown exported backend {backend!r}; choose from {sorted(_NEEDS)}"
            raise DetectorOptionError(msg)
        if not available(backend):
            need = ", ".join(_NEEDS[backend])
            msg = f"the {backend} backend needs {need}, not installed: {_INSTALL[backend]}"
            raise WeightsError(msg)
        if imgsz <= 0 or imgsz % 32:
            msg = f"image size must be a positive multiple of 32, not {imgsz}"
            raise DetectorOptionError(msg)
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
        self.weights, self.precision, self.threads = src, precision, threads
        if model_file is not None:
            self.path = self.model_file = Path(model_file)
        elif precision == "int8":
            self.path = self.model_file = int8_folder(src) / f"{src.stem}.xml"
            if not self.model_file.is_file():
                msg = (
                    f"no INT8 detector in {self.model_file.parent}: make it with "
                    "`socialnav quantize` (or use precision fp32)"
                )
                raise WeightsError(msg)
        else:
            self.path = self._export(src, progress)
            self.model_file = next(self.path.glob("*.xml")) if backend == "openvino" else self.path
        self.streams = streams
        self._compiled: dict[int, Any] = {}  # by input width
        self._local = threading.local()  # a thread's own infer requests (OpenVINO)
        self._lock = threading.Lock()
        if backend == "onnx":
            self._session = _onnx_session(self.path, self.device)

    def _export(self, src: Path, progress: bool) -> Path:
        folder = cache_dir() / f"{src.stem}-{sha256_of(src)[:16]}-{self.backend}-dynamic"
        target = folder / f"{src.stem}{_SUFFIX[self.backend]}"
        if target.exists():
            return target
        with _cache_lock(folder):  # another process may be exporting it
            if not target.exists():
                self._export_into(src, folder, progress)
        return target

    def _export_into(self, src: Path, folder: Path, progress: bool) -> None:
        if progress:
            _log.info("exporting %s to %s (once) into %s …", src.name, self.backend, folder)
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

    #: Threads may call ``detect`` at once: each gets its own OpenVINO infer request (ONNX
    #: Runtime's ``run`` is thread-safe); they compute in parallel on ``streams`` streams.
    concurrent = True

    def _runner(self, shape: tuple[int, int]) -> Callable[[np.ndarray], np.ndarray]:
        """The network for inputs of ``shape`` (h, w): OpenVINO compiled for inputs ``w`` wide
        and up to ``imgsz`` high (once, for all threads; an infer request per thread), or ONNX.

        One compiled model serves every height of a width: the full size's band of rows
        (``AlternatingDetector``) changes height with the camera's tilt, and each new height
        costs about 50 ms once instead of a compilation's 0.8 s (the outputs are the same to
        the bit as a model compiled for the one shape; Zen 1 EPYC, INT8)."""
        if self.backend == "onnx":
            name = self._session.get_inputs()[0].name
            return lambda img: self._session.run(None, {name: network_input(img)})[0]
        runs = self._local.__dict__.setdefault("runs", {})
        width = shape[1]
        run = runs.get(width)
        if run is not None:
            return run
        with self._lock:
            compiled = self._compiled.get(width)
            if compiled is None:
                import openvino as ov

                core = ov.Core()
                model = core.read_model(self.model_file)
                model.reshape([1, 3, ov.Dimension(1, max(self.imgsz, shape[0])), width])
                model = _takes_images(model)
                config = openvino_config(self.threads, self.streams)
                compiled = self._compiled[width] = core.compile_model(model, "CPU", config)
            request, out = compiled.create_infer_request(), compiled.outputs[0]
        with _FIRST_ARRAY:
            # OpenVINO's bindings set up numpy on their first array, and two threads doing that
            # at once deadlock (one holds the set-up's once-flag waiting for Python's lock, the
            # other the lock waiting for the flag): two detector threads hung on their first
            # frames. The first array is made here, one thread at a time.
            request.get_input_tensor().data  # noqa: B018
        run = runs[width] = lambda img: request.infer({0: img[None]})[out]
        return run

    def letterbox(
        self, rgb: np.ndarray, imgsz: int | None = None
    ) -> tuple[np.ndarray, float, tuple[int, int]]:
        """The image scaled to ``imgsz`` (default: this detector's) and padded with grey as
        ultralytics does, (H, W, 3) uint8 (``network_input`` makes the network's tensor of it);
        the scale and the padding (left, top)."""
        import cv2

        r, (nh, nw), (top, left), (H, W) = letterbox_params(rgb.shape[:2], imgsz or self.imgsz)
        img = rgb if (nh, nw) == rgb.shape[:2] else cv2.resize(rgb, (nw, nh))
        canvas = np.full((H, W, 3), 114, np.uint8)
        canvas[top : top + nh, left : left + nw] = img
        return canvas, r, (left, top)

    def detect(self, rgb: np.ndarray) -> Detections:
        """Letterbox, run the exported network, keep persons, non-maximum suppression."""
        import cv2

        img, r, (left, top) = self.letterbox(np.asarray(rgb))
        pred = self._runner(img.shape[:2])(img)[0]  # (4 + 80, anchors): cx, cy, w, h, scores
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


def network_input(img: np.ndarray) -> np.ndarray:
    """The exported network's input tensor of a letterboxed image: (1, 3, H, W) float32 in
    [0, 1]."""
    return np.ascontiguousarray(img.transpose(2, 0, 1)[None], dtype=np.float32) / 255.0


def _takes_images(model: Any) -> Any:
    """The OpenVINO model with ``network_input`` built in: it takes (1, H, W, 3) uint8 images.
    OpenVINO converts them in its own threads, without Python's lock, and the result is the
    same to the bit; done in numpy, it cost 8 ms of a 640 frame's 97 on two AVX2-capped cores
    (README "Speed")."""
    import openvino as ov
    from openvino.preprocess import PrePostProcessor

    ppp = PrePostProcessor(model)
    ppp.input().tensor().set_element_type(ov.Type.u8).set_layout(ov.Layout("NHWC"))
    ppp.input().model().set_layout(ov.Layout("NCHW"))
    ppp.input().preprocess().convert_element_type(ov.Type.f32).scale(255.0)
    return ppp.build()


def openvino_config(threads: int | None, streams: int = 1) -> dict[str, Any]:
    """OpenVINO's CPU settings: ``streams`` streams (requests computing at once, one per
    thread that calls ``detect``), ``threads`` inference threads each (None: OpenVINO's
    choice, every core), threads not pinned to cores, and float32 arithmetic wherever the
    model is not INT8. OpenVINO's
    default on a CPU with bf16 units (AMX, AVX-512 BF16) is bfloat16, which moves boxes enough
    that a real HSR frame's person lost their floor position; FP32 means float32 here on every
    CPU, so every class computes the same boxes."""
    # not pinned: the pipeline's own threads share the cores with the streams (pinned, the
    # replay on two cores made 24.2 frames/s against 29.0 unpinned, capped to AVX2: README)
    config: dict[str, Any] = {"INFERENCE_PRECISION_HINT": "f32", "ENABLE_CPU_PINNING": False}
    if streams == 1:
        config["PERFORMANCE_HINT"] = "LATENCY"
        if threads is not None:
            config["INFERENCE_NUM_THREADS"] = threads
    else:
        config["NUM_STREAMS"] = streams
        if threads is not None:
            config["INFERENCE_NUM_THREADS"] = threads * streams
    return config


def int8_folder(weights: Path) -> Path:
    """Where the INT8 OpenVINO model of ``weights`` is cached (``socialnav quantize``)."""
    return cache_dir() / f"{weights.stem}-{sha256_of(weights)[:16]}-openvino-int8"


def int8_status(weights: Path | None = None) -> tuple[bool, str]:
    """Whether the cached INT8 model of ``weights`` (default: yolov8n) passed its gate, and why
    not (no model yet, the gate failed, the CPU runs no INT8)."""
    import json

    src = Path(weights) if weights is not None else default_weights()
    record = int8_folder(src) / "calibration.json"
    if not record.is_file():
        return False, "no INT8 model yet"
    try:
        doc = json.loads(record.read_text())
        gate = doc["gate"]
    except (OSError, ValueError, KeyError) as err:
        return False, f"{record} unreadable ({err})"
    if not _this_recipe(doc):
        return False, f"the INT8 model was made by an older recipe ({record})"
    if not gate.get("passed"):
        return False, f"the INT8 model failed its gate against FP32 ({record})"
    return True, "gate passed"


def cpu_runs_int8() -> bool:
    """Whether OpenVINO lists INT8 among the CPU's optimisation capabilities."""
    import openvino as ov

    return "INT8" in ov.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")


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
    reach only ``fast_reach`` metres (``Detections.reach``). Given the camera's view
    (``detect_at``'s ``view``), the full pass after the first looks only at the rows where
    people beyond ``fast_reach`` can stand (``perception.band.far_rows``; on the sample 256 of
    480 rows, 0.55 of the whole image's time) and says that it finds people from
    ``fast_reach`` on (``Detections.near``): the near ones are the fast passes'.

    Args:
        full, fast: the detectors.
        every: the full one runs on every ``every``-th frame.
        fast_reach: range [m] within which ``fast`` finds people reliably (at 320 px, 100 %
            recall within 6 m on the sample recording: scripts/bench_perception.py).
        band: whether the full pass takes the far people's rows only when the view is known.
        far: the farthest person the band is for [m] (depth beyond ``LocalizeConfig.
            max_depth``, 8 m, is not localised).
        band_share: a band taller than this share of the image: the whole image instead.
    """

    def __init__(
        self,
        full: Detector,
        fast: Detector,
        every: int,
        fast_reach: float = 6.0,
        *,
        band: bool = True,
        far: float = 9.0,
        band_share: float = 0.75,
    ) -> None:
        if every < 1:
            msg = f"the full image size must come every N ≥ 1 frames, not {every}"
            raise DetectorOptionError(msg)
        self.full, self.fast, self.every, self.fast_reach = full, fast, every, fast_reach
        self.band, self.far, self.band_share = band, far, band_share
        self.precision = getattr(full, "precision", "fp32")
        self.concurrent = getattr(full, "concurrent", False) and getattr(fast, "concurrent", False)
        self.streams = min(getattr(full, "streams", 1), getattr(fast, "streams", 1))
        self._count = 0

    def detect(self, rgb: np.ndarray) -> Detections:
        """The next image of a stream (the full size on the 1st, the ``every + 1``-th, …)."""
        k, self._count = self._count, self._count + 1
        return self.detect_at(rgb, k)

    def detect_at(
        self, rgb: np.ndarray, index: int, view: tuple[CameraModel, Transform] | None = None
    ) -> Detections:
        """Image ``index`` of a stream (from 0), whatever order the calls come in: threads that
        detect frames at once keep the schedule of one that takes them in turn. ``view``: the
        camera and its optical frame in a world frame whose floor is z = 0."""
        if index % self.every:
            det = self.fast.detect(rgb)
            return Detections(det.boxes, det.scores, min(det.reach, self.fast_reach))
        # the first frame of a stream looks at the whole image: no one is tracked yet, and no
        # fast frame came before it (a one-frame recording would find no near person)
        rows = self.rows(np.shape(rgb)[0], view) if index else None
        if rows is None:
            return self.full.detect(rgb)
        top, bottom = rows
        if bottom <= top:  # no far person can be in view
            return Detections(np.zeros((0, 4)), np.zeros(0), near=self.fast_reach)
        det = self.full.detect(rgb[top:bottom])
        boxes = det.boxes + np.array([0, top, 0, top], np.float32)
        # a box cut by the band's edge is a near person's (the fast passes find them)
        keep = (top == 0) | (boxes[:, 1] > top + 1)
        keep &= (bottom == np.shape(rgb)[0]) | (boxes[:, 3] < bottom - 1)
        return Detections(boxes[keep], det.scores[keep], det.reach, self.fast_reach)

    def rows(
        self, height: int, view: tuple[CameraModel, Transform] | None
    ) -> tuple[int, int] | None:
        """The rows ``[top, bottom)`` the full pass looks at in an image of ``height`` rows;
        None for the whole image (no band, no view, no fast frames to find the near people, or a
        band nearly as tall)."""
        if not self.band or view is None or self.every == 1:
            return None
        camera, pose = view
        if camera.height != height:
            return None  # the camera model is not this image's: no band to trust
        top, bottom = far_rows(camera, pose, self.fast_reach, max(self.far, self.fast_reach))
        if bottom - top > self.band_share * height:
            return None
        return top, bottom


#: Detector precisions: ``auto`` takes INT8 where OpenVINO runs INT8 on this CPU and the INT8
#: model passed its gate against FP32 (``perception.quantize``), FP32 otherwise.
PRECISIONS = ("auto", "fp32", "int8")

#: Calibration images for INT8: () → (calibration images, held-out images, what they are).
Calibration = Callable[[], tuple[list[np.ndarray], list[np.ndarray], str]]


def ensure_int8(
    calibration: Calibration, weights: str | Path | None = None, *, progress: bool = True
) -> Path:
    """The INT8 OpenVINO model of ``weights`` (default: yolov8n), quantized from
    ``calibration``'s images on first use (about a minute) and cached; its folder."""

    src = Path(weights) if weights is not None else default_weights()
    folder = int8_folder(src)
    if int8_current(folder):
        return folder
    with _cache_lock(folder):  # replay --jobs workers start together: one quantizes
        if int8_current(folder):
            return folder
        _quantize_into(folder, src, calibration, progress)
    return folder


def int8_current(folder: Path) -> bool:
    """Whether ``folder`` holds an INT8 model made by today's recipe (its gate passed or not)."""
    import json

    try:
        return _this_recipe(json.loads((folder / "calibration.json").read_text()))
    except (OSError, ValueError):
        return False


def _this_recipe(record: dict[str, Any]) -> bool:
    """Whether a ``calibration.json`` record was made by today's recipe (recipe 1 wrote none)."""
    from perception.quantize import RECIPE

    return record.get("recipe", 1) == RECIPE


@contextmanager
def _cache_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder``'s entry in the cache, across processes."""
    import fcntl

    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.with_name(folder.name + ".lock"), "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _quantize_into(folder: Path, src: Path, calibration: Calibration, progress: bool) -> None:
    from perception.quantize import quantize

    images, held_out, source = calibration()
    if progress:
        _log.info(
            "quantizing %s to INT8 (once) on %d images of %s into %s …",
            src.name,
            len(images),
            source,
            folder,
        )
    fp32 = ExportedDetector("openvino", src, progress=progress)
    gates = quantize(fp32, folder, images, held_out, source=source)
    if progress:
        _log.info(
            "INT8 against FP32 on %d held-out images: %s",
            len(held_out),
            ", ".join(
                f"{size}: {g.found}/{g.boxes} boxes, median IoU {g.median_iou:.3f}"
                for size, g in gates.items()
            ),
        )


def resolve_precision(
    precision: str,
    backend: str,
    weights: str | Path | None = None,
    calibration: Calibration | None = None,
    *,
    progress: bool = True,
) -> tuple[str, str]:
    """The precision a detector runs in, and why: ``fp32`` or ``int8`` (see ``PRECISIONS``).

    Raises:
        ValueError: an unknown precision, or ``int8`` for a backend other than OpenVINO.
        WeightsError: ``int8`` without a cached INT8 model and no ``calibration`` to make one.
    """
    if precision not in PRECISIONS:
        msg = f"precision must be one of {', '.join(PRECISIONS)}, not {precision!r}"
        raise DetectorOptionError(msg)
    if precision == "fp32":
        return "fp32", "asked for"
    if backend != "openvino":
        if precision == "int8":
            msg = f"the INT8 detector runs on OpenVINO only, not {backend}"
            raise DetectorOptionError(msg)
        return "fp32", f"the {backend} backend runs FP32"
    if precision == "int8":
        if calibration is not None:
            ensure_int8(calibration, weights, progress=progress)
        return "int8", "asked for"
    if not cpu_runs_int8():
        return "fp32", "OpenVINO runs no INT8 on this CPU"
    if calibration is not None:
        ensure_int8(calibration, weights, progress=progress)
    ok, why = int8_status(None if weights is None else Path(weights))
    return ("int8", "this CPU runs INT8; " + why) if ok else ("fp32", why)


def make_backend(
    backend: str = "auto",
    weights: str | Path | None = None,
    *,
    imgsz: int = 640,
    conf: float = 0.25,
    fast_imgsz: int | None = None,
    full_every: int = 1,
    device: str = "cpu",
    precision: str = "fp32",
    threads: int | None = None,
    streams: int = 1,
    calibration: Calibration | None = None,
    full_band: bool = True,
) -> Detector:
    """A detector: ``pytorch``, ``openvino``, ``onnx``, or ``auto`` (the fastest installed for
    ``device``); with ``fast_imgsz`` and ``full_every`` > 1, an ``AlternatingDetector`` that runs
    ``imgsz`` on every ``full_every``-th frame and ``fast_imgsz`` on the others.

    Args:
        device: ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (a CUDA GPU when torch sees one). On
            a GPU ``auto`` picks the pytorch backend (OpenVINO runs on the CPU only; on the CPU
            the exported networks are faster).
        precision: ``fp32``, ``int8`` (OpenVINO only) or ``auto`` (``resolve_precision``); the
            detector's ``precision`` attribute says which it runs.
        threads: OpenVINO's inference threads (None: every core), per stream.
        streams: OpenVINO streams: images detected at once by as many threads.
        calibration: images to quantize on when the INT8 model is not cached yet.
        full_band: alternating, the full size looks at the far people's rows only
            (``AlternatingDetector``'s ``band``).

    Raises:
        ValueError: an unknown backend, device or precision name.
        WeightsError, DeviceError: see ``UltralyticsDetector`` and ``ExportedDetector``.
    """
    device = resolve_device(device)
    if backend == "auto":
        preference = PREFERENCE if device == "cpu" else ("pytorch",)
        backend = next(b for b in preference if b == "pytorch" or available(b))
    if backend not in BACKENDS:
        msg = f"unknown detector backend {backend!r}; choose from auto, {', '.join(BACKENDS)}"
        raise DetectorOptionError(msg)
    chosen, _ = resolve_precision(precision, backend, weights, calibration)
    if fast_imgsz is not None and full_every > 1:

        def one(size: int) -> Detector:
            return make_backend(
                backend,
                weights,
                imgsz=size,
                conf=conf,
                device=device,
                precision=chosen,
                threads=threads,
                streams=streams,
            )

        return AlternatingDetector(one(imgsz), one(fast_imgsz), full_every, band=full_band)
    if backend == "pytorch":
        return UltralyticsDetector(weights, conf=conf, imgsz=imgsz, device=device)
    return ExportedDetector(
        backend,
        weights,
        imgsz=imgsz,
        conf=conf,
        device=device,
        precision=chosen,
        threads=threads,
        streams=streams,
    )
