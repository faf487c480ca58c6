"""Person sprites for the sample recording, cut out of ultralytics' real photographs.

The persons of ``bus.jpg`` (shipped inside the ultralytics package) are found once with the real
YOLOv8 detector; each box is segmented with GrabCut (seeded by the box: outside is background, a
central column is person) and trimmed so the feet lie on the sprite's bottom row.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from perception.detector import Detector, UltralyticsDetector
from perception.errors import PerceptionError
from sampleworld.world import Sprite

__all__ = ["asset_path", "cut_out", "person_sprites"]


def asset_path(name: str) -> Path:
    """A sample image shipped inside the installed ultralytics package."""
    import importlib.util

    spec = importlib.util.find_spec("ultralytics")
    if spec is None or not spec.submodule_search_locations:
        msg = "the sample recording needs ultralytics: pip install ultralytics-opencv-headless"
        raise FileNotFoundError(msg)
    path = Path(next(iter(spec.submodule_search_locations))) / "assets" / name
    if not path.is_file():
        msg = f"{path} is missing from the ultralytics package"
        raise FileNotFoundError(msg)
    return path


def cut_out(rgb: np.ndarray, box: np.ndarray, iterations: int = 5) -> Sprite:
    """The person inside ``box`` (x1, y1, x2, y2) of ``rgb``, segmented with GrabCut."""
    h, w = rgb.shape[:2]
    x1, y1, x2, y2 = (int(v) for v in np.rint(box))
    x1, y1, x2, y2 = max(x1, 0), max(y1, 0), min(x2, w), min(y2, h)
    mask = np.full((h, w), cv2.GC_BGD, np.uint8)
    mask[y1:y2, x1:x2] = cv2.GC_PR_FGD
    bw = x2 - x1
    mask[y1 + (y2 - y1) // 8 : y2 - (y2 - y1) // 10, x1 + 2 * bw // 5 : x2 - 2 * bw // 5] = (
        cv2.GC_FGD
    )
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    # the rect is unused when the mask initialises the cut
    cv2.grabCut(
        rgb[..., ::-1].copy(), mask, (0, 0, 0, 0), bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK
    )
    person = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
    # keep the largest connected blob, fill its holes a little
    n, lab, stats, _ = cv2.connectedComponentsWithStats(person.astype(np.uint8), connectivity=8)
    if n > 1:
        person = lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    person = (
        cv2.morphologyEx(person.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0
    )
    rows = np.nonzero(person.any(axis=1))[0]
    cols = np.nonzero(person.any(axis=0))[0]
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    return Sprite(np.ascontiguousarray(rgb[r0:r1, c0:c1]), person[r0:r1, c0:c1].copy())


def person_sprites(detector: Detector | None = None, min_score: float = 0.5) -> list[Sprite]:
    """Full-body persons of ``bus.jpg`` (boxes not touching the left or right border)."""
    path = asset_path("bus.jpg")
    bgr = cv2.imread(str(path))
    if bgr is None:
        msg = f"{path} is not a readable image"
        raise FileNotFoundError(msg)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    det = (detector or UltralyticsDetector()).detect(rgb)
    w = rgb.shape[1]
    sprites = []
    for box, score in sorted(zip(det.boxes, det.scores), key=lambda bs: float(bs[0][0])):
        if score < min_score or box[0] < 3 or box[2] > w - 3:
            continue
        sprites.append(cut_out(rgb, box))
    if not sprites:
        msg = "no full-body person found in bus.jpg; the detector or its weights are wrong"
        raise PerceptionError(msg)
    return sprites


#: Sample-world seeds of the INT8 detector's calibration and held-out frames (the sample
#: recording itself is seed 0: neither set holds its frames).
CALIBRATION_SEEDS = (1, 2)


def calibration_images(
    every: int = 3, held_out_every: int = 10
) -> tuple[list[np.ndarray], list[np.ndarray], str]:
    """Images to quantize the detector on (``perception.backends.Calibration``): the sample
    world's camera with the sensor noise of seed 1, every ``every``-th frame (80 images); held
    out for the gate, seed 2's every ``held_out_every``-th frame from the 3rd on, and
    ultralytics' two real photographs (``bus.jpg``, ``zidane.jpg``)."""
    from sampleworld.world import SampleWorld

    sprites = person_sprites()
    sets = []
    for seed, start, step in zip(CALIBRATION_SEEDS, (0, 2), (every, held_out_every), strict=True):
        world = SampleWorld(sprites, seed=seed)
        rng = np.random.default_rng(seed)
        sets.append([world.sensor_frame(int(ns), rng)[0] for ns in world.stamps()[start::step]])
    photos = []
    for name in _PHOTOS:
        bgr = cv2.imread(str(asset_path(name)))
        if bgr is None:
            msg = f"{asset_path(name)} is not a readable image"
            raise FileNotFoundError(msg)
        photos.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    source = (
        f"the sample world (seed {CALIBRATION_SEEDS[0]}, one frame in {every}; held out: seed "
        f"{CALIBRATION_SEEDS[1]}, one in {held_out_every}, and {', '.join(_PHOTOS)})"
    )
    return sets[0], sets[1] + photos, source


_PHOTOS = ("bus.jpg", "zidane.jpg")
