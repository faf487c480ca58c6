import numpy as np
import pytest

from bags.errors import BagError
from bags.reader import IMAGE, Recording, SyncConfig, resolve_topics
from tests.bags.conftest import MS, write_recording
from tests.realdata import REAL


def test_frames_in_all_storage_formats(recording):
    path, _storage = recording
    with Recording([path]) as rec:
        assert rec.topics.rgb.endswith("/rgb/image_raw") and rec.topics.scan == "/scan"
        frames = list(rec.frames())
        assert [f.rgbd.rgb[0, 0, 0] for f in frames] == [0, 1, 2, 3, 4]
        assert [float(f.rgbd.depth[0, 0]) for f in frames] == [1.0, 2.0, 3.0, 4.0, 5.0]
        assert frames[0].rgbd.stamp_ns == 1_000 * MS
        assert frames[0].rgbd.camera.frame_id == "cam_optical"
        # scans are 1 ms after each TF tick; the nearest to frame 2 (t = 1.2 s) is the 5th
        assert frames[2].scan.stamp_ns == 1_200 * MS and frames[2].scan.ranges[0] == 6.0
        assert frames[0].goal is None and frames[2].goal.xy.tolist() == [4.0, 1.0]
        # TF at the image stamp: the base moved 0.1 m per 50 ms
        T = rec.tf.lookup("odom", "cam_optical", frames[2].rgbd.stamp_ns)
        np.testing.assert_allclose(T.apply(np.zeros(3)), [0.4, 0, 1.0])
        assert not rec.skipped


def test_pairing_tolerance(tmp_path):
    path = write_recording(tmp_path / "late", "mcap", depth_offset_ns=30 * MS)
    with Recording([path]) as rec:
        assert list(rec.frames()) == []
        assert rec.skipped["no depth image within the pairing tolerance"] == 5
    with Recording([path], sync=SyncConfig(pair_tolerance_ns=40 * MS)) as rec:
        assert len(list(rec.frames())) == 5


def test_tiago_ros1_profile_and_overrides(tmp_path):
    path = write_recording(tmp_path / "r.bag", "ros1", ros2_names=False)
    with Recording([path], profile="tiago-ros1") as rec:
        assert rec.topics.goal == "/move_base_simple/goal" and rec.topics.odom is None
        assert len(list(rec.frames())) == 5
    with pytest.raises(
        BagError,
        match=r"profile tiago-ros2: rgb topic .* not in the recording \(candidates: .*/xtion/",
    ):
        Recording([path], profile="tiago-ros2").__enter__()


def test_auto_topic_choice_rules():
    avail = {
        "/cam/rgb/image_raw": IMAGE,
        "/cam/rgb/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
        "/cam/depth/image_raw": IMAGE,
        "/cam/depth_registered/image_raw": IMAGE,
        "/cam/rgb/camera_info": "sensor_msgs/msg/CameraInfo",
        "/cam/depth/camera_info": "sensor_msgs/msg/CameraInfo",
        "/scan_raw": "sensor_msgs/msg/LaserScan",
        "/scan": "sensor_msgs/msg/LaserScan",
    }
    t = resolve_topics(avail)
    assert (t.rgb, t.depth, t.camera_info, t.scan) == (
        "/cam/rgb/image_raw",
        "/cam/depth_registered/image_raw",
        "/cam/rgb/camera_info",
        "/scan",
    )
    assert resolve_topics(avail, overrides={"scan": "/scan_raw"}).scan == "/scan_raw"
    with pytest.raises(BagError, match=r"ambiguous rgb topic: /a/rgb/image_raw, /b/rgb/image_raw"):
        resolve_topics({"/a/rgb/image_raw": IMAGE, "/b/rgb/image_raw": IMAGE, **avail})
    with pytest.raises(
        BagError, match=r"no depth topic found \(candidates of type .*: /cam/rgb/image_raw\)"
    ):
        resolve_topics({"/cam/rgb/image_raw": IMAGE})
    with pytest.raises(BagError, match="scan topic /nope is not in the recording"):
        resolve_topics(avail, overrides={"scan": "/nope"})


def test_unreadable_inputs(tmp_path):
    with pytest.raises(BagError, match="recording not found"):
        Recording([tmp_path / "missing.bag"]).__enter__()
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 20)
    with pytest.raises(BagError, match="cannot read"):
        Recording([bad]).__enter__()
    folder = tmp_path / "notabag"
    folder.mkdir()
    with pytest.raises(BagError, match="cannot read"):
        Recording([folder]).__enter__()


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real not present")
def test_real_hsr_rgbd_bags_decode():
    bags = sorted(REAL.glob("hero_rgbd_person_*.bag"))
    assert len(bags) == 5
    # one frame each; their depth is stamped 0.11–0.34 s before the colour image (no hardware
    # sync), so pairing needs a wider tolerance than the 30 Hz default
    for bag in bags:
        with Recording([bag], sync=SyncConfig(pair_tolerance_ns=400 * MS)) as rec:
            assert rec.topics.rgb == "/hero/head_rgbd_sensor/rgb/image_raw"
            assert rec.topics.depth == "/hero/head_rgbd_sensor/depth_registered/image"
            frames = list(rec.frames())
            assert len(frames) == 1, rec.skipped
            f = frames[0].rgbd
            assert f.rgb.shape == (480, 640, 3) and f.camera.K[0, 0] == pytest.approx(537, abs=5)
            valid = np.isfinite(f.depth).mean()
            assert 0.15 < valid < 0.6


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real not present")
def test_real_leg_tracker_scans():
    with Recording(
        [REAL / "leg_tracker_demo_stationary_simple_environment.bag"], require_camera=False
    ) as rec:
        scans = list(rec.scans())
    assert len(scans) == 1265
    assert scans[0].frame_id == "laser" and len(scans[0].ranges) == 512
    assert scans[0].range_max == pytest.approx(5.6, abs=0.01)


@pytest.mark.parametrize("storage", ["ros1", "mcap", "sqlite3"])
def test_truncated_recordings_fail_cleanly(tmp_path, storage):
    path = write_recording(tmp_path / ("r.bag" if storage == "ros1" else "r"), storage)
    f = path if path.is_file() else next(q for q in path.iterdir() if q.suffix in (".mcap", ".db3"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(BagError, match=r"cannot read|is damaged"), Recording([path]) as rec:
        list(rec.frames())


def test_recording_split_over_two_ros1_files(tmp_path):
    a = write_recording(tmp_path / "a.bag", "ros1", n=3)
    b = write_recording(tmp_path / "b.bag", "ros1", n=3, start_ms=2_000)
    with Recording([a, b]) as rec:
        stamps = [f.rgbd.stamp_ns // MS for f in rec.frames()]
    assert stamps == [1_000, 1_100, 1_200, 2_000, 2_100, 2_200]


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real not present")
def test_cli_on_a_bag_without_camera_topics(capsys):
    from socialnav.cli import main

    assert main(["calib", str(REAL / "leg_tracker_demo_stationary_simple_environment.bag")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no rgb topic found" in err and len(err.splitlines()) == 1
