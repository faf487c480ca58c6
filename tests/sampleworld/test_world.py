"""The synthetic sample recording: script, geometry, sensors and the written bags.

These tests use a drawn sprite (no detector needed); tests/socialnav/test_sample_bag.py runs the
real YOLOv8n on the recording made from real photographs.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from bags.reader import Recording
from calib.calibfile import body_rpy
from calib.camera import depth_sigma
from calib.floor import estimate_floor
from sampleworld.world import (
    GOAL,
    GROUND_TRUTH_TOPIC,
    LEG_RADIUS,
    SEC,
    SampleWorld,
    Sprite,
    read_ground_truth,
    write_sample,
)


def _sprite(h=300, w=120):
    yy, xx = np.mgrid[0:h, 0:w]
    mask = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2 < 1
    return Sprite(np.full((h, w, 3), 60, np.uint8), mask)


@pytest.fixture(scope="module")
def world():
    return SampleWorld([_sprite()])


def test_script_matches_the_brief(world):
    stamps = world.stamps()
    assert len(stamps) >= 200 and np.all(np.diff(stamps) == SEC // 10)  # ≥ 20 s at 10 Hz
    roles = world.roles()
    assert roles.count("queue") == 5 and roles.count("group") + roles.count("leaver") == 3
    assert roles.count("passer-by") == 1
    end, _ = world.robot_pose(int(stamps[-1]))
    assert 7.0 <= world.path_length <= 9.0
    people = world.people_xy(int(stamps[0]))
    queue = people[[i for i, r in enumerate(roles) if r == "queue"]]
    # queue: behind the goal, spacing 0.75-0.95 m; the robot ends 1 m behind the tail
    gaps = np.linalg.norm(np.diff(np.vstack([GOAL, queue]), axis=0), axis=1)
    assert np.all((gaps >= 0.75) & (gaps <= 0.95))
    assert np.linalg.norm(end - queue[-1]) == pytest.approx(1.0, abs=1e-6)
    # the head looks down by 15° in the TF chain
    _, pitch, _ = body_rpy(world.camera_pose(int(stamps[0])).rotation)
    assert math.degrees(pitch) == pytest.approx(15.0, abs=1e-6)


def test_a_queued_person_is_hidden_behind_another_for_two_seconds(world):
    stamps = world.stamps()
    queue = [i for i, r in enumerate(world.roles()) if r == "queue"]
    hidden = np.zeros((len(stamps), len(queue)), dtype=bool)
    for k in range(0, len(stamps), 2):
        visible, alone = world.visibility(int(stamps[k]))
        # in the frame (it would cover pixels) but almost nothing of it shows
        hidden[k] = (alone[queue] > 500) & (visible[queue] < 0.05 * alone[queue])
    hidden[1::2] = hidden[0::2][: len(hidden[1::2])]
    longest = max(_longest_run(hidden[:, j]) for j in range(len(queue)))
    assert longest / 10.0 >= 2.0


def _longest_run(a):
    best = run = 0
    for v in a:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def _range_towards(world, scan, xy):
    """The scan's range along the ray nearest to ``xy``, and the distance to ``xy``."""
    laser = world.laser_pose(scan.stamp_ns)
    rel = laser.inverse().apply(np.array([[*xy, laser.translation[2]]]))[0]
    angle, dist = math.atan2(rel[1], rel[0]), float(np.hypot(rel[0], rel[1]))
    i = round((angle - scan.angle_min) / scan.angle_increment)
    assert 0 <= i < len(scan.ranges), "the spot is outside the scan's field of view"
    return float(scan.ranges[i]), dist


def test_the_leaver_walks_away_out_of_the_cameras_view_in_the_lidars(world):
    leaver = world.roles().index("leaver")
    t_leave = int(world.stamps()[0] + 20 * SEC)
    spot = world.people_xy(t_leave)[leaver]
    _, alone = world.visibility(t_leave)
    assert alone[leaver] == 0  # the camera does not see the spot
    rng = np.random.default_rng(0)
    r, dist = _range_towards(world, world.scan(t_leave - SEC, rng), spot)
    assert r == pytest.approx(dist - LEG_RADIUS, abs=0.05)  # the legs are seen
    r, dist = _range_towards(world, world.scan(t_leave + 2 * SEC, rng), spot)
    assert r > dist + 0.5  # the lidar sees past the spot once they left


def test_depth_is_consistent_with_the_geometry(world):
    ns = int(world.stamps()[60])
    _, z, _, _ = world.render(ns)
    cam = world.camera
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    px = np.stack([u.ravel(), v.ravel()], 1).astype(float)
    ok = np.isfinite(z.ravel())
    pts = world.camera_pose(ns).apply(cam.backproject(px[ok], z.ravel()[ok]))
    # nothing below the floor or beyond the walls; the bottom rows see the floor
    assert pts[:, 2].min() > -1e-3
    assert pts[:, 0].min() > -2.0 - 1e-3 and pts[:, 1].max() < 5.0 + 1e-3
    bottom = world.camera_pose(ns).apply(
        cam.backproject(np.array([[320.0, 479.0]]), z[479, 320:321])
    )
    assert bottom[0, 2] == pytest.approx(0.0, abs=1e-4)


def test_floor_estimate_recovers_the_true_camera_pose(world):
    ns = int(world.stamps()[0])
    _, depth = world.sensor_frame(ns, np.random.default_rng(3))
    est = estimate_floor(depth, world.camera, np.random.default_rng(0))
    pose = world.camera_pose(ns)
    roll, pitch, _ = body_rpy(pose.rotation)
    assert abs(est.height - pose.translation[2]) < 0.02
    assert abs(math.degrees(est.pitch - pitch)) < 0.5
    assert abs(math.degrees(est.roll - roll)) < 0.5


@pytest.mark.parametrize("ros1", [False, True])
def test_written_recording_reads_back(tmp_path, ros1):
    out = tmp_path / ("sample.bag" if ros1 else "sample")
    write_sample(out, [_sprite()], ros1=ros1, duration=0.5, progress=False)
    assert out.exists() and not any(p.name.startswith(".") for p in tmp_path.iterdir())
    if not ros1:  # the files inside carry the final name, not the temporary one
        assert sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "sample.mcap"]
    world = SampleWorld([_sprite()], ros1=ros1, duration=0.5)
    with Recording([out], profile="auto") as rec:
        frames = list(rec.frames())
        assert rec.topics.rgb == (
            "/xtion/rgb/image_raw" if ros1 else "/head_front_camera/rgb/image_raw"
        )
        assert not rec.skipped
        assert len(frames) == 5
        f = frames[2]
        assert f.rgbd.rgb.shape == (480, 640, 3) and f.rgbd.depth.dtype == np.float32
        assert f.scan is not None and f.goal is not None
        np.testing.assert_allclose(f.goal.xy, GOAL)
        truth = world.camera_pose(f.rgbd.stamp_ns)
        got = rec.tf.lookup("odom", f.rgbd.camera.frame_id, f.rgbd.stamp_ns)
        np.testing.assert_allclose(got.translation, truth.translation, atol=2e-3)
        np.testing.assert_allclose(got.rotation, truth.rotation, atol=2e-3)
        # depth: the same geometry in both variants (16UC1 mm is rounded to 1 mm)
        _, z, _, _ = world.render(f.rgbd.stamp_ns)
        ok = np.isfinite(f.rgbd.depth)
        assert ok.mean() > 0.8
        err = np.abs(f.rgbd.depth[ok] - z[ok]) / depth_sigma(z[ok])
        assert np.median(err) == pytest.approx(0.674, abs=0.05)  # |N(0, 1)|: median 0.674
    gt = read_ground_truth(out)
    assert len(gt) == 5
    first = gt[min(gt)]
    np.testing.assert_allclose(first[:, :2], world.people_xy(min(gt)), atol=1e-9)
    np.testing.assert_allclose(first[:, 2], world.heights())
    assert GROUND_TRUTH_TOPIC == "/ground_truth/people"


def test_existing_output_is_refused(tmp_path):
    from bags.errors import BagError

    out = tmp_path / "sample"
    out.mkdir()
    with pytest.raises(BagError, match="exists"):
        write_sample(out, [_sprite()], duration=0.2, progress=False)


def _original_rosbag() -> bool:
    import subprocess

    probe = subprocess.run(["/usr/bin/python3", "-c", "import rosbag"], capture_output=True)
    return probe.returncode == 0


@pytest.mark.skipif(
    not Path("/usr/bin/python3").exists() or not _original_rosbag(),
    reason="Debian's python3-rosbag (the original ROS 1 reader) is not installed",
)
def test_ros1_sample_reads_with_the_original_rosbag(tmp_path):
    import json
    import subprocess

    out = tmp_path / "sample.bag"
    write_sample(out, [_sprite()], ros1=True, duration=0.3, progress=False)
    code = (
        "import collections, json, rosbag, sys\n"
        "c = collections.Counter()\n"
        "enc = None\n"
        "for topic, msg, _ in rosbag.Bag(sys.argv[1]).read_messages():\n"
        "    c[topic] += 1\n"
        "    if topic.endswith('depth_registered/image_raw'): enc = msg.encoding\n"
        "print(json.dumps({'counts': c, 'depth': enc}))\n"
    )
    res = subprocess.run(
        ["/usr/bin/python3", "-c", code, str(out)], capture_output=True, text=True, check=True
    )
    got = json.loads(res.stdout)
    assert got["depth"] == "16UC1"
    assert got["counts"]["/xtion/rgb/image_raw"] == 3
    assert got["counts"]["/ground_truth/people"] == 3
    assert got["counts"]["/tf_static"] == 1
