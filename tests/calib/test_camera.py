import numpy as np
import pytest

from calib.camera import CameraModel
from calib.errors import CalibError

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])


def test_pinhole_projection_by_hand():
    cam = CameraModel(640, 480, K, [], "none", "cam")
    # (0.4, -0.2, 2) → u = 500·0.2 + 320 = 420, v = 500·(-0.1) + 240 = 190
    np.testing.assert_allclose(cam.project(np.array([[0.4, -0.2, 2.0]])), [[420.0, 190.0]])
    np.testing.assert_allclose(
        cam.backproject(np.array([[420.0, 190.0]]), [2.0]), [[0.4, -0.2, 2.0]]
    )
    assert np.isnan(cam.project(np.array([[0.0, 0.0, -1.0]]))).all()


def test_radial_distortion_by_hand():
    # k1 = 0.1: a point at normalised (0.2, 0) moves to 0.2·(1 + 0.1·0.04) = 0.2008
    cam = CameraModel(640, 480, K, [0.1, 0, 0, 0, 0], "plumb_bob")
    np.testing.assert_allclose(
        cam.project(np.array([[0.4, 0.0, 2.0]])), [[320 + 500 * 0.2008, 240]]
    )
    np.testing.assert_allclose(
        cam.undistort_points(np.array([[320 + 500 * 0.2008, 240]])), [[0.2, 0]], atol=1e-9
    )


@pytest.mark.parametrize(
    ("model", "D"),
    [
        ("plumb_bob", [0.1, -0.25, 0.001, -0.002, 0.07]),
        ("rational_polynomial", [0.1, -0.25, 0.001, -0.002, 0.07, 0.02, -0.01, 0.005]),
    ],
)
def test_distorted_round_trip(model, D):
    cam = CameraModel(640, 480, K, D, model)
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-0.8, 0.8, (50, 2)), rng.uniform(0.5, 8.0, 50)]
    pts[:, :2] *= pts[:, 2:3] * 0.6
    np.testing.assert_allclose(cam.backproject(cam.project(pts), pts[:, 2]), pts, atol=1e-7)


def test_camera_validation():
    with pytest.raises(CalibError, match="focal lengths must be positive"):
        CameraModel(640, 480, np.zeros((3, 3)), [])
    with pytest.raises(CalibError, match="unknown distortion model 'fisheye'"):
        CameraModel(640, 480, K, [0.1], "fisheye")
    with pytest.raises(CalibError, match="plumb_bob takes 5 coefficients, got 8"):
        CameraModel(640, 480, K, [0.1] * 8, "plumb_bob")
    # ROS often sends 5 zeros for no distortion, or an empty D: both fine
    assert not CameraModel(640, 480, K, [], "plumb_bob").distorted
