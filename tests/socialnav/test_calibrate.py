import numpy as np
import pytest

from bags.messages import MessageFactory
from bags.reader import typestore_for
from calib.calibfile import camera_pose, read_calibration
from calib.camera import CameraModel
from socialnav.cli import main
from tests.helpers import K, render_floor

CAM = CameraModel(640, 480, K, [], "plumb_bob", "cam_optical")


def _floor_bag(path, h=1.15, pitch_deg=15.0, roll_deg=0.5, with_tf=True):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore_for(False)
    f = MessageFactory(store, False)
    rng = np.random.default_rng(0)
    pose = camera_pose(np.array([0.1, 0.0, h]), np.deg2rad(roll_deg), np.deg2rad(pitch_deg), 0.0)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}

        def put(topic, t, msg):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=store)
            w.write(conns[topic], t, f.serialize(msg))

        put("/cam/rgb/camera_info", 0, f.camera_info(0, CAM))
        if with_tf:
            put("/tf_static", 0, f.tf([("base_footprint", "cam_optical", 0, pose)]))
        for k in range(3):
            t = (k + 1) * 100_000_000
            depth = render_floor(h, np.deg2rad(pitch_deg), np.deg2rad(roll_deg), 0.003, rng)
            put(
                "/cam/rgb/image_raw",
                t,
                f.image(t, "cam_optical", np.zeros((480, 640, 3), np.uint8), "rgb8"),
            )
            put(
                "/cam/depth_registered/image_raw",
                t,
                f.image(t, "cam_optical", depth.astype(np.float32), "32FC1"),
            )
    return path


def test_calib_compares_with_tf_and_writes_yaml(tmp_path, capsys):
    bag = _floor_bag(tmp_path / "floor")
    out = tmp_path / "calib.yaml"
    assert main(["calib", str(bag), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "floor estimate from 3 frames" in text and "difference: height" in text
    cal = read_calibration(out)
    assert cal.pose.translation[2] == pytest.approx(1.15, abs=0.02)
    body_x = cal.pose.rotation @ np.array([0.0, 0.0, 1.0])  # optical axis in the robot frame
    assert np.rad2deg(np.arcsin(-body_x[2])) == pytest.approx(15.0, abs=0.5)
    assert main(["calib", str(bag), "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err


def test_calib_without_tf_and_bad_input(tmp_path, capsys):
    bag = _floor_bag(tmp_path / "notf", with_tf=False)
    assert main(["calib", str(bag)]) == 0
    assert "no TF from base_footprint" in capsys.readouterr().out
    (tmp_path / "empty").mkdir()
    assert main(["calib", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("socialnav: error: cannot read") and len(err.splitlines()) == 1
