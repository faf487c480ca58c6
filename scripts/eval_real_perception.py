"""Perception on the real HSR recordings (shared/data/real/hero_rgbd_person_*.bag, no TF).

Detects and localises people in each frame with the calibration file
``tests/data/hsr_head.yaml`` and compares each hand-labelled person (``tests/data/hsr_people.json``:
torso rectangles) with the range of their torso's depth pixels. Targets (issue 4): the person in
front is found in every frame within 0.20 m of their torso's range; people in the background are
found where their depth is valid.

    .venv/bin/python scripts/eval_real_perception.py [--imgsz 640 320] [--backend auto]
                                                     [--precision fp32|int8|auto]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real"
LABELS = ROOT / "tests" / "data" / "hsr_people.json"
CALIB = ROOT / "tests" / "data" / "hsr_head.yaml"


def evaluate(detector, labels: dict, calib) -> list[tuple[str, str, object]]:
    """(bag, person, LabelCheck) for every labelled person in every frame."""
    from bags.reader import Recording, SyncConfig
    from perception.evaluate import check_label
    from perception.localize import localize

    rows = []
    for name, frame in labels["frames"].items():
        # one frame per bag; its colour and depth images are 0.2-0.3 s apart
        with Recording([REAL / name], sync=SyncConfig(pair_tolerance_ns=400_000_000)) as rec:
            rgbd = next(rec.frames()).rgbd
        det = detector.detect(rgbd.rgb)
        obs, _ = localize(rgbd.stamp_ns, rgbd.depth, rgbd.camera, calib.pose, det.boxes, det.scores)
        people = {"front": frame["front"], **frame["background"]}
        for who, rect in people.items():
            check = check_label(rect, det.boxes, obs, rgbd.depth, rgbd.camera, calib.pose)
            rows.append((name, who, check))
    return rows


def main() -> None:
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--imgsz", nargs="+", type=int, default=[640, 320])
    p.add_argument("--backend", default="auto")
    p.add_argument("--conf", type=float, default=0.25)
    p.add_argument("--precision", default="fp32", help="fp32, int8 (socialnav quantize) or auto")
    args = p.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    if not REAL.is_dir():
        raise SystemExit(f"no real recordings at {REAL}")
    from calib.calibfile import read_calibration
    from perception.backends import make_backend

    labels = json.loads(LABELS.read_text())
    calib = read_calibration(CALIB)
    for imgsz in args.imgsz:
        det = make_backend(args.backend, imgsz=imgsz, conf=args.conf, precision=args.precision)
        rows = evaluate(det, labels, calib)
        kind = f"{getattr(det, 'backend', 'pytorch')} {det.precision}"  # type: ignore[attr-defined]
        print(f"\n{type(det).__name__} {kind} imgsz {imgsz}")
        cols = ("torso m", "detected", "observed m", "error m")
        print(f"{'frame':10} {'person':6} " + " ".join(f"{c:>10}" for c in cols))
        for name, who, c in rows:
            ref = "-" if c.reference is None else f"{c.reference:.3f}"
            seen = "-" if c.observed is None else f"{c.observed:.3f}"
            err = "-" if c.error is None else f"{c.error:+.3f}"
            print(f"{name[-12:-4]:10} {who:6} {ref:>10} {c.detected!s:>10} {seen:>10} {err:>10}")
        front = [c for _, w, c in rows if w == "front"]
        ok = sum(c.error is not None and abs(c.error) <= 0.20 for c in front)
        print(f"front person found within 0.20 m in {ok} of {len(front)} frames")
        back = [c for _, w, c in rows if w != "front"]
        valid = [c for c in back if c.reference is not None]
        found = [c for c in valid if c.observed is not None]
        ghosts = sum(c.observed is not None for c in back if c.reference is None)
        print(
            f"background: {len(valid)} of {len(back)} labelled person-frames have valid depth; "
            f"{sum(c.detected for c in valid)} detected, {len(found)} localised, "
            f"max |error| {max((abs(c.error) for c in found), default=float('nan')):.3f} m; "
            f"without valid depth: {ghosts} localised"
        )


if __name__ == "__main__":
    main()
