"""The far people's rows (perception.band) and the alternating detector's full size on them."""

import math

import numpy as np
import pytest

from calib.camera import CameraModel
from calib.transform import Transform
from perception.backends import AlternatingDetector
from perception.band import far_rows
from perception.detector import Detections

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
CAMERA = CameraModel(640, 480, K, np.zeros(5))
#: optical axes in the world: z forward along x, x right (-y), y down (-z); 1 m above the floor
LEVEL = Transform(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), [0, 0, 1.0])


def test_a_level_camera_sees_far_people_between_their_heads_and_feet_at_the_near_ring():
    # the widest bearing in view is 32° (u = 320 - 500 tan 32° = 7.6 px; 33° is outside):
    # there a point 5 m away lies 5 cos 32° = 4.240 m ahead, 1 m below (feet) or above (head,
    # 2 m tall) the camera: rows 240 ± 500 / 4.240 = 240 ± 117.92
    assert far_rows(CAMERA, LEVEL, 5.0, 10.0, margin=0, step=1) == (122, 358)
    # widened by 16 px and rounded out to multiples of 32 rows
    assert far_rows(CAMERA, LEVEL, 5.0, 10.0) == (96, 384)
    # nearer people reach farther up and down
    top, bottom = far_rows(CAMERA, LEVEL, 3.0, 10.0, margin=0, step=1)
    assert top < 122 and bottom > 358


def test_no_rows_when_no_far_person_can_be_in_view():
    # looking straight down from 1 m: the floor 5 m away is out of view
    down = Transform(np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), [0, 0, 1])
    assert far_rows(CAMERA, down, 5.0, 10.0) == (0, 0)


def test_a_camera_tilted_down_moves_the_band_up():
    pitch = math.radians(15)  # the sample's head camera looks 15° down
    c, s = math.cos(pitch), math.sin(pitch)
    # the optical axis (c, 0, -s), its x axis (0, -1, 0), its y axis z × x = (-s, 0, -c)
    tilted = Transform(np.array([[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]]), [0, 0, 1.0])
    top, bottom = far_rows(CAMERA, tilted, 5.0, 10.0, margin=0, step=1)
    # 5 m straight ahead a head is 11.3° above the horizon, 26.3° above the axis: row
    # 240 - 500 tan 26.3° = -7, above the image; the feet 3.7° above the axis: row 207.8, and
    # lower at the sides of the view, where the ring comes nearer ahead (the level case's 358
    # against 340 straight ahead)
    assert top == 0
    assert 208 < bottom < 240


@pytest.mark.parametrize(("near", "far"), [(0.0, 5.0), (6.0, 5.0), (1.0, math.inf)])
def test_distances_out_of_order_are_refused(near, far):
    with pytest.raises(ValueError, match="0 < near <= far"):
        far_rows(CAMERA, LEVEL, near, far)


class Boxes:
    """A detector that answers fixed boxes in the image it is given, and records its shape."""

    def __init__(self, boxes: list[list[float]], score: float) -> None:
        self.boxes, self.score, self.shapes = np.array(boxes, float), score, []

    def detect(self, rgb):
        self.shapes.append(rgb.shape[:2])
        return Detections(self.boxes, np.full(len(self.boxes), self.score))


def test_the_full_size_looks_at_the_far_rows_only_and_leaves_the_near_people_to_the_fast():
    img = np.zeros((480, 640, 3), np.uint8)
    view = (CAMERA, LEVEL)
    top, bottom = far_rows(CAMERA, LEVEL, 6.0, 9.0)
    # in the band's own coordinates: a far person inside, one cut at its top, one at its bottom
    full = Boxes([[10, 40, 30, 120], [100, 0, 160, 200], [300, 50, 380, bottom - top]], 0.5)
    fast = Boxes([[0, 0, 640, 480]], 0.25)
    both = AlternatingDetector(full, fast, every=2)
    # the first frame takes the whole image: no fast frame came before it to find the near
    assert len(both.detect_at(img, 0, view).boxes) == 3 and full.shapes == [(480, 640)]
    det = both.detect_at(img, 2, view)
    assert full.shapes[1:] == [(bottom - top, 640)]
    np.testing.assert_array_equal(det.boxes, [[10, 40 + top, 30, 120 + top]])
    assert (det.near, det.reach) == (6.0, math.inf)  # the near people are the fast passes'
    fast_det = both.detect_at(img, 1, view)  # a fast frame: the whole image, as before
    assert fast.shapes == [(480, 640)] and (fast_det.near, fast_det.reach) == (0.0, 6.0)
    # without a view, or with the band off, the full size takes the whole image
    assert len(both.detect_at(img, 4).boxes) == 3 and full.shapes[-1] == (480, 640)
    off = AlternatingDetector(full, fast, every=2, band=False)
    assert off.detect_at(img, 2, view).near == 0.0 and full.shapes[-1] == (480, 640)
    # nor with the full size on every frame: no fast frame would find the near people
    always = AlternatingDetector(full, fast, every=1)
    assert always.detect_at(img, 2, view).near == 0.0 and full.shapes[-1] == (480, 640)


def test_a_band_nearly_as_tall_as_the_image_is_the_whole_image():
    img = np.zeros((480, 640, 3), np.uint8)
    full, fast = Boxes([[0, 0, 10, 10]], 0.5), Boxes([], 0.25)
    both = AlternatingDetector(full, fast, every=2, fast_reach=2.0)  # 2 m: nearly every row
    assert both.rows(480, (CAMERA, LEVEL)) is None
    assert both.detect_at(img, 2, (CAMERA, LEVEL)).near == 0.0 and full.shapes == [(480, 640)]
    # a camera model of another image size than the image's: no band either
    assert AlternatingDetector(full, fast, every=2).rows(240, (CAMERA, LEVEL)) is None
