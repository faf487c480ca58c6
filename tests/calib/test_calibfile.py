import numpy as np
import pytest

from calib.calibfile import Calibration, camera_pose, read_calibration
from calib.camera import CameraModel
from calib.errors import CalibError

DOC = """
robot_frame: base_footprint
camera_frame: xtion_rgb_optical_frame
camera_pose:
  xyz: [0.1, 0.0, 1.2]
  rpy_deg: [0.0, 90.0, 0.0]
intrinsics:
  width: 640
  height: 480
  K: [500, 0, 320, 0, 500, 240, 0, 0, 1]
  D: [0.01, 0, 0, 0, 0]
"""


def test_read_by_hand(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(DOC)
    cal = read_calibration(f)
    assert cal.camera_frame == "xtion_rgb_optical_frame" and cal.camera.width == 640
    # pitched 90° down: the optical axis (z) points at the floor, image "down" (y) points backwards
    np.testing.assert_allclose(cal.pose.apply(np.array([0.0, 0.0, 1.0])), [0.1, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(
        cal.pose.apply(np.array([0.0, 1.0, 0.0])), [-0.9, 0, 1.2], atol=1e-12
    )


def test_level_camera_looks_along_x():
    pose = camera_pose(np.zeros(3), 0.0, 0.0, 0.0)
    np.testing.assert_allclose(pose.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # z → forward
    np.testing.assert_allclose(pose.rotation @ [1, 0, 0], [0, -1, 0], atol=1e-12)  # x → right


def test_yaml_round_trip(tmp_path):
    pose = camera_pose(np.array([0.05, -0.02, 1.1]), 0.01, np.deg2rad(17), -0.2)
    cam = CameraModel(
        640, 480, np.array([[500.0, 0, 320], [0, 501, 241], [0, 0, 1]]), [0.1, 0, 0, 0, 0]
    )
    f = tmp_path / "c.yaml"
    f.write_text(Calibration("base_footprint", "cam", pose, cam).to_yaml())
    back = read_calibration(f)
    np.testing.assert_allclose(back.pose.matrix(), pose.matrix(), atol=1e-6)
    np.testing.assert_allclose(back.camera.K, cam.K)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("camera_pose: 3", "expected a mapping with camera_pose"),
        (
            "camera_pose: {xyz: [0, 0], rpy_deg: [0, 0, 0]}",
            r"camera_pose\.xyz: expected 3 finite numbers",
        ),
        ("camera_pose: {xyz: [0, 0, 1], rpy_deg: [0, a, 0]}", r"camera_pose\.rpy_deg"),
        (
            "camera_pose: {xyz: [0, 0, 1], rpy_deg: [0, 0, 0]}\nintrinsics: {width: 640}",
            "intrinsics",
        ),
        ("camera_pose: [", "cannot read calibration"),
    ],
)
def test_bad_files(tmp_path, text, message):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(CalibError, match=message):
        read_calibration(f)


def test_unparsable_file_is_one_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("robot_frame: base\n.PHONY: demo test\n  x: [\n")
    with pytest.raises(CalibError) as info:
        read_calibration(f)
    assert "\n" not in str(info.value)
    assert str(info.value).startswith(f"{f}: cannot read calibration (")
    assert "at line" in str(info.value)
    f.write_bytes(b"robot_frame: \xff\n")
    with pytest.raises(CalibError, match="cannot read calibration"):
        read_calibration(f)
