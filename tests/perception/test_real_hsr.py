"""Perception on the real HSR recordings (no TF: a calibration file), against hand labels."""

import json
from pathlib import Path

import numpy as np
import pytest

from calib.calibfile import camera_pose, read_calibration
from calib.camera import CameraModel
from calib.records import PersonObservation
from perception.evaluate import check_label, torso_range
from tests.realdata import REAL

DATA = Path(__file__).resolve().parents[1] / "data"
K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
CAM = CameraModel(640, 480, K, [], "none", "cam")
LEVEL = camera_pose(np.array([0.0, 0.0, 1.0]), 0.0, 0.0, 0.0)


def test_torso_range_hand_computed():
    depth = np.full((480, 640), np.nan, np.float32)
    depth[200:260, 400:440] = 3.0  # a torso right of centre at depth 3 m
    # centre pixel (420, 230): 100 px right → x = 3 · 100/500 = 0.6 m; range √(3² + 0.6²)
    assert torso_range(depth, CAM, LEVEL, (400, 200, 440, 260)) == pytest.approx(np.hypot(3, 0.6))
    assert torso_range(depth, CAM, LEVEL, (0, 0, 40, 40)) is None  # no valid depth
    depth[200:260, 400:440] = 9.5  # beyond the sensor's usable range
    assert torso_range(depth, CAM, LEVEL, (400, 200, 440, 260)) is None


def test_check_label_matches_the_smallest_box_whose_torso_region_holds_the_label():
    depth = np.full((480, 640), 2.0, np.float32)
    rect = (310, 200, 330, 230)  # centre (320, 215)
    near = np.array([200.0, 50.0, 440.0, 480.0])  # torso region x 272-368, y 114.5-286
    small = np.array([300.0, 160.0, 340.0, 300.0])
    obs = [PersonObservation(0, np.array([2.15, 0.0]), np.eye(2) * 0.01, 0.9, near)]
    # only the large box was localised: the person's own (smaller) box has no observation
    check = check_label(rect, np.stack([near, small]), obs, depth, CAM, LEVEL)
    assert check.detected and check.observed is None and check.reference == pytest.approx(2.0)
    check = check_label(rect, near[None], obs, depth, CAM, LEVEL)
    assert check.observed == pytest.approx(2.0) and check.error == pytest.approx(0.0)
    # a box whose torso region misses the label's centre is someone else's
    assert not check_label(rect, np.array([[0.0, 0, 100, 400]]), [], depth, CAM, LEVEL).detected


@pytest.fixture(scope="module")
def hsr_checks():
    if not REAL.is_dir():
        pytest.skip("shared/data/real not present")
    import sys

    sys.path.insert(0, str(DATA.parents[1] / "scripts"))
    from eval_real_perception import evaluate

    from perception.backends import make_backend

    labels = json.loads((DATA / "hsr_people.json").read_text())
    calib = read_calibration(DATA / "hsr_head.yaml")
    return evaluate(make_backend("auto", imgsz=640, conf=0.25), labels, calib)


def test_person_in_front_is_found_in_every_frame_at_their_torso_range(hsr_checks):
    front = [c for _, who, c in hsr_checks if who == "front"]
    assert len(front) == 5
    for c in front:
        assert c.reference == pytest.approx(1.8, abs=0.25)  # the labels sit on their torso
        assert abs(c.error) <= 0.20


def test_background_people_are_found_where_their_depth_is_valid(hsr_checks):
    back = [c for _, who, c in hsr_checks if who != "front"]
    valid = [c for c in back if c.reference is not None]
    assert len(valid) == 15  # A, B, C in each frame; D stands beyond the sensor's range
    assert sum(c.detected for c in valid) >= 14
    for c in valid:
        if c.detected:
            assert c.observed is not None and abs(c.error) <= 0.20
    # no observation for people whose depth is not valid (D, about 9.9 m away)
    assert all(c.observed is None for c in back if c.reference is None)
