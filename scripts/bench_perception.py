"""Perception on the sample recording against its ground truth, and detector speed.

    .venv/bin/python scripts/bench_perception.py [--bag DIR] [--backend pytorch openvino]
                                                 [--imgsz 640 320] [--every 1] [--alternate 4]

For each backend and image size: recall of the people fully in view within 6 m (and within what
the pass claims to find: the alternating detector's full size, on the far people's rows only,
claims none within 6 m, ``Detections.near``), floor-position error (median, 90th percentile),
frames without ghosts (an observation > 0.5 m from every true person), and the median time of
detection + localisation per frame; with ``--alternate N`` also the replay's detector (the first
size every N frames, the second between) and how many far people (6–9 m) its full size finds on
the far people's rows only (as in a replay) and on the whole image. Then the boxes of the
exported backends against PyTorch's (IoU of boxes with score ≥ 0.5) on ultralytics' sample
images and on recording frames.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from bags.reader import Recording
from perception.backends import make_backend
from perception.localize import localize
from perception.quantize import box_iou as iou
from sampleworld.sprites import asset_path, person_sprites
from sampleworld.world import SampleWorld, read_ground_truth
from socialnav.demo import sample_recording

MAX_RANGE = 6.0  # people fully in view (SampleWorld.fully_in_view) within 6 m count for recall
FAR = (6.0, 9.0)  # the far people of the full size's band of rows [m]
GHOST = 0.5


_IN_VIEW: dict[int, np.ndarray] = {}


def in_view(world: SampleWorld, ns: int) -> np.ndarray:
    """``world.fully_in_view`` (a full render), computed once per frame for all detectors."""
    if ns not in _IN_VIEW:
        _IN_VIEW[ns] = world.fully_in_view(ns)
    return _IN_VIEW[ns]


def _judged_frames(bag: Path, every: int) -> Iterator[tuple[int, Any, Any, np.ndarray]]:
    """(index, frame, camera pose, true floor positions (n, 2)) of every ``every``-th frame."""
    truth = read_ground_truth(bag)
    with Recording([bag]) as rec:
        for k, f in enumerate(rec.frames()):
            if k % every == 0:
                ns = f.rgbd.stamp_ns
                yield k, f, rec.tf.lookup("odom", f.rgbd.camera.frame_id, ns), truth[ns][:, :2]


def _errors(xy: np.ndarray, want: np.ndarray) -> list[float]:
    """Floor errors of the true positions ``want`` matched one to one to observations ``xy``
    within ``GHOST``."""
    if len(want) == 0 or len(xy) == 0:
        return []
    cost = np.linalg.norm(xy[:, None] - want[None], axis=2)
    r, c = linear_sum_assignment(cost)
    return cost[r, c][cost[r, c] <= GHOST].tolist()


def evaluate(bag: Path, detector, every: int, world: SampleWorld) -> dict[str, float]:
    total = 0
    errors: list[float] = []
    ghost_frames = frames = 0
    times: list[float] = []
    at = getattr(detector, "detect_at", None)  # the replay's schedule, with the view
    for k, f, pose, gt in _judged_frames(bag, every):
        t0 = time.perf_counter()
        det = at(f.rgbd.rgb, k, (f.rgbd.camera, pose)) if at else detector.detect(f.rgbd.rgb)
        obs, _ = localize(f.rgbd.stamp_ns, f.rgbd.depth, f.rgbd.camera, pose, det.boxes, det.scores)
        times.append(time.perf_counter() - t0)
        dist = np.linalg.norm(gt - pose.translation[:2], axis=1)  # what this pass claims
        want = in_view(world, f.rgbd.stamp_ns) & (dist <= min(MAX_RANGE, det.reach))
        want &= dist >= det.near
        frames += 1
        xy = np.array([o.xy for o in obs]).reshape(-1, 2)
        d = np.linalg.norm(xy[:, None] - gt[None], axis=2)
        if len(xy) and np.any(d.min(axis=1) > GHOST):
            ghost_frames += 1
        total += int(want.sum())
        errors += _errors(xy, gt[want])
    e = np.array(errors) if errors else np.array([np.nan])
    return {
        "recall %": 100.0 * len(errors) / max(total, 1),
        "people in view": total,
        "error median m": float(np.median(e)),
        "error p90 m": float(np.percentile(e, 90)),
        "frames without ghosts %": 100.0 * (frames - ghost_frames) / max(frames, 1),
        "detect+localise median ms": 1000.0 * float(np.median(times[3:])),
        "_times": times[3:],
    }


def far_people(bag: Path, detector, world: SampleWorld, every: int) -> None:
    """The far people (fully in view, ``FAR`` metres away) that an alternating detector's full
    size finds on the whole image and on the band of rows it looks at in a replay
    (``perception.band``): found, and the floor error of those found."""
    found: dict[str, list[float]] = {"whole image": [], "far rows only": []}
    rows = frames = total = 0
    for _, f, pose, gt in _judged_frames(bag, every):
        dist = np.linalg.norm(gt - pose.translation[:2], axis=1)
        want = in_view(world, f.rgbd.stamp_ns) & (dist >= FAR[0]) & (dist <= FAR[1])
        view = (f.rgbd.camera, pose)
        top, bottom = detector.rows(f.rgbd.rgb.shape[0], view) or (0, f.rgbd.rgb.shape[0])
        rows += bottom - top
        frames += 1
        total += int(want.sum())
        for name, det in (
            ("whole image", detector.full.detect(f.rgbd.rgb)),
            ("far rows only", detector.detect_at(f.rgbd.rgb, detector.every, view)),
        ):
            obs, _ = localize(
                f.rgbd.stamp_ns, f.rgbd.depth, f.rgbd.camera, pose, det.boxes, det.scores
            )
            found[name] += _errors(np.array([o.xy for o in obs]).reshape(-1, 2), gt[want])
    print(
        f"  far people ({FAR[0]:g}–{FAR[1]:g} m) by the full size, on {rows / frames:.0f} rows "
        "a frame on average:"
    )
    for name, errors in found.items():
        e = np.array(errors) if errors else np.array([np.nan])
        print(
            f"    {name:13}: {len(errors)}/{total} ({100 * len(errors) / max(total, 1):.1f} %), "
            f"floor error median {np.median(e):.3f} m, p90 {np.percentile(e, 90):.3f} m"
        )


def compare_boxes(reference, other, images: list[np.ndarray]) -> float:
    """Smallest IoU between matched boxes of score ≥ 0.5 (reference's boxes all matched)."""
    worst = 1.0
    for img in images:
        a, b = reference.detect(img), other.detect(img)
        a_boxes = a.boxes[a.scores >= 0.5]
        if len(a_boxes) == 0:
            continue
        if len(b) == 0:
            return 0.0
        m = iou(a_boxes, b.boxes)
        worst = min(worst, float(m.max(axis=1).min()))
    return worst


def _make(backend: str, **kw):
    """``make_backend`` for a name of ``--backend`` (``openvino-int8``: the INT8 detector)."""
    name, _, precision = backend.partition("-")
    return make_backend(name, precision=precision or "fp32", **kw)


def main() -> None:
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, help="sample recording (default: the demo's cached one)")
    p.add_argument(
        "--backend",
        nargs="+",
        default=["pytorch", "openvino", "openvino-int8"],
        help="detectors: pytorch, openvino, onnx (FP32), openvino-int8 (socialnav quantize)",
    )
    p.add_argument("--imgsz", nargs="+", type=int, default=[640, 320])
    p.add_argument("--every", type=int, default=1, help="use every N-th frame")
    p.add_argument("--conf", type=float, default=0.25, help="detector confidence threshold")
    p.add_argument(
        "--alternate",
        type=int,
        metavar="N",
        help="also the replay's detector: the first --imgsz every N frames, the second between",
    )
    args = p.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    bag = args.bag or sample_recording()
    world = SampleWorld(person_sprites())
    detectors = {}
    print(f"sample recording: {bag}")
    header = None
    for backend in args.backend:
        for imgsz in args.imgsz:
            det = _make(backend, imgsz=imgsz, conf=args.conf)
            detectors[backend, imgsz] = det
            res = evaluate(bag, det, args.every, world)
            res.pop("_times")
            if header is None:
                header = "backend   imgsz  " + "  ".join(f"{k:>14}" for k in res)
                print(header)
            print(f"{backend:9} {imgsz:5}  " + "  ".join(f"{v:14.3f}" for v in res.values()))
    if args.alternate and len(args.imgsz) == 2:
        full, fast = args.imgsz
        for backend in args.backend:
            det = _make(
                backend, imgsz=full, conf=args.conf, fast_imgsz=fast, full_every=args.alternate
            )
            res = evaluate(bag, det, args.every, world)
            mean = 1000.0 * float(np.mean(res.pop("_times")))
            name = f"{full}/{fast}:{args.alternate}"
            print(f"{backend:9} {name:5}  " + "  ".join(f"{v:14.3f}" for v in res.values()))
            print(f"  (alternating: mean detect+localise {mean:.1f} ms per frame)")
            if det.band:
                far_people(bag, det, world, args.every)
    images = [
        cv2.cvtColor(cv2.imread(str(asset_path(n))), cv2.COLOR_BGR2RGB)
        for n in ("bus.jpg", "zidane.jpg")
    ]
    with Recording([bag]) as rec:
        frames = [f.rgbd.rgb for k, f in enumerate(rec.frames()) if k % 20 == 0]
    for (backend, imgsz), det in detectors.items():
        if backend.endswith("-int8") and (fp32 := detectors.get(("openvino", imgsz))):
            print(
                f"{backend} {imgsz} vs openvino (FP32) {imgsz}: smallest IoU of boxes (score ≥ "
                f"0.5) on recording frames {compare_boxes(fp32, det, frames):.3f}, on bus.jpg, "
                f"zidane.jpg {compare_boxes(fp32, det, images):.3f}"
            )
        ref = detectors.get(("pytorch", imgsz))
        if backend == "pytorch" or ref is None:
            continue
        ours = compare_boxes(ref, det, frames)
        # the sample images are not 4:3: compare them at the exported backend's own shape
        print(
            f"{backend} {imgsz} vs pytorch {imgsz}: smallest IoU of boxes (score ≥ 0.5) on "
            f"recording frames {ours:.3f}"
        )
        ref_img = make_backend("pytorch", imgsz=imgsz, conf=0.25)
        print(
            f"{backend} {imgsz} vs pytorch {imgsz} on bus.jpg, zidane.jpg: "
            f"{compare_boxes(ref_img, det, images):.3f}"
        )


if __name__ == "__main__":
    main()
