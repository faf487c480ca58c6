"""The replay pipeline: outputs, their formats, faults and bad input."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bags.errors import BagError
from costmap.model import load_model
from perception.localize import LocalizeConfig
from socialnav.cli import main
from socialnav.config import Config
from socialnav.pipeline import ReplayError
from socialnav.replay.recording import replay_recording
from tests.bags.conftest import write_recording
from tests.helpers import NoPeople, OnePerson


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_outputs_and_their_formats(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    out = tmp_path / "out"
    cfg = Config(localize=LocalizeConfig(min_valid=4))  # the test images are 8×6
    summary = replay_recording([bag], out, OnePerson(), model, cfg, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["bag", "summary.json", "tracks.jsonl"]
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["frames"] == {"read": 6, "processed": 6, "costmaps": 6, "skipped": 0}
    assert set(summary["seconds"]) == {
        "decode",
        "pose",
        "detect",
        "localise",
        "track",
        "grid",
        "network",
        "write",
    }
    lines = [json.loads(x) for x in (out / "tracks.jsonl").read_text().splitlines()]
    assert len(lines) == 6 and lines[0]["frame_id"] == "odom"
    assert set(lines[-1]["tracks"][0]) == {"id", "x", "y", "vx", "vy", "state"}
    assert lines[-1]["tracks"][0]["state"] == "confirmed"
    # the output bag, read by an independent reader (mcap + mcap-ros2-support)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = (out / "bag").glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = list(reader.iter_decoded_messages())
    grids = [m for _, c, _, m in msgs if c.topic == "/social_costmap"]
    people = [m for _, c, _, m in msgs if c.topic == "/social_costmap/people"]
    assert len(grids) == len(people) == 6
    g = grids[-1]
    assert (g.info.width, g.info.height) == (120, 120)
    assert g.info.resolution == pytest.approx(0.2)
    assert g.header.frame_id == "odom"
    # the grid is centred on the robot (odom → base_footprint moved 0.1 m per 50 ms)
    robot_x = lines[-1]["stamp_ns"] / 1e9
    assert g.info.origin.position.x + 12.0 == pytest.approx(0.2 * (robot_x - 1.0) * 10, abs=0.11)
    assert len(people[-1].poses) == 1


def test_every_n_frames_and_no_goal(tmp_path, model, capsys):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    s = replay_recording(
        [bag], tmp_path / "out", NoPeople(), model, Config(every=3), progress=False
    )
    assert s["frames"]["costmaps"] == 2
    # tracks.jsonl still has a line for every processed frame
    assert len((tmp_path / "out" / "tracks.jsonl").read_text().splitlines()) == 6
    # the goal arrives after the first frames: said once
    assert capsys.readouterr().err.count("no goal yet") == 1


def test_no_tf_without_calib_skips_frames_with_the_reason(tmp_path, model, capsys):
    bag = write_recording(tmp_path / "rec", "mcap", n=4, tf=False)
    s = replay_recording([bag], tmp_path / "out", NoPeople(), model, progress=False)
    assert s["frames"]["processed"] == 0 and s["frames"]["read"] == 4
    (reason,) = s["skipped"]
    assert "no TF" in reason and "--calib" in reason and s["skipped"][reason] == 4
    assert capsys.readouterr().err.count("warning") == 1  # one warning per reason


def test_calibration_file_replaces_tf(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=4, tf=False)
    calib = tmp_path / "cam.yaml"
    calib.write_text(
        "robot_frame: base_footprint\ncamera_frame: cam_optical\n"
        "camera_pose:\n  xyz: [0.0, 0.0, 1.0]\n  rpy_deg: [0.0, 0.0, 0.0]\n"
        "intrinsics:\n  width: 8\n  height: 6\n  K: [12.0, 0, 4, 0, 12.0, 3, 0, 0, 1]\n"
        "  D: []\n  distortion_model: plumb_bob\n"
    )
    cfg = Config(calib=str(calib), localize=LocalizeConfig(min_valid=4))
    seen = []
    s = replay_recording(
        [bag],
        tmp_path / "out",
        OnePerson(),
        model,
        cfg,
        progress=False,
        sink=lambda r: seen.append((r.frame.rgbd.camera.K[0, 0], r.robot_yaw)),
    )
    # the file's intrinsics, not the recording's (10); its world is the robot's frame: heading 0
    assert seen == [(12.0, 0.0)] * 4
    assert s["frames"]["processed"] == 4 and s["camera_pose"] == "calibration"
    assert s["world_frame"] == "base_footprint"


def test_time_going_backwards_and_duplicates_are_skipped(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=5, stamps_ms=[1000, 1100, 1050, 1100, 1300])
    s = replay_recording([bag], tmp_path / "out", NoPeople(), model, progress=False)
    assert s["frames"]["processed"] == 3
    assert s["skipped"] == {"rgb stamp not after the previous frame": 2}


def test_existing_output_is_refused_and_kept(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=2)
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    with pytest.raises(ReplayError, match="exists"):
        replay_recording([bag], out, NoPeople(), model, progress=False)
    assert (out / "mine.txt").read_text() == "keep"


def test_interrupt_leaves_nothing_that_looks_complete(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)

    def interrupt(_):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replay_recording([bag], tmp_path / "out", NoPeople(), model, progress=False, sink=interrupt)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]


def test_truncated_bag_fails_cleanly(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    f = next(bag.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(BagError):
        replay_recording([bag], tmp_path / "out", NoPeople(), model, progress=False)
    assert not (tmp_path / "out").exists() and not (tmp_path / ".out.partial").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["replay", "nope", "--out", "o"], "recording not found: nope"),
        (["replay", "empty", "--out", "o"], "neither a ROS 1 .bag file nor a ROS 2 bag folder"),
        (["replay", "notes.txt", "--out", "o"], "neither a ROS 1 .bag file nor a ROS 2 bag folder"),
        (["replay", "BAG", "--out", "o", "--goal", "1;2"], "--goal must be X,Y"),
        (["replay", "BAG", "--out", "o", "--topic", "rgb"], "--topic must be ROLE=/topic"),
        (
            ["replay", "BAG", "--out", "o", "--calib", "none.yaml"],
            "command line: --calib: file not found: none.yaml",
        ),
        (
            ["replay", "BAG", "--out", "o", "--imgsz", "100"],
            "command line: --imgsz: a positive multiple of 32, not 100",
        ),
        (["replay", "BAG", "--out", "o", "--fast-imgsz", "0"], "--fast-imgsz: a positive"),
        (["replay", "BAG", "--out", "o", "--full-every", "0"], "--full-every: an integer ≥ 1"),
        (["replay", "BAG", "--out", "o", "--every", "0"], "--every: an integer ≥ 1, not 0"),
        (["replay", "BAG", "--out", "o", "--conf", "2"], "--conf: between 0 and 1, not 2.0"),
        (
            ["replay", "BAG", "--out", "o", "--pair-tolerance", "-5"],
            "--pair-tolerance-ms: a number of milliseconds ≥ 0 (below 1e6), not -5.0",
        ),
        (["replay", "BAG", "--out", "o", "--params", "none.yaml"], "cannot read none.yaml"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, monkeypatch, args, message):
    bag = write_recording(tmp_path / "rec", "mcap", n=2)
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("")
    monkeypatch.chdir(tmp_path)
    assert main([a.replace("BAG", str(bag)) for a in args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_goal_option_overrides_the_recording(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=3)
    seen = []
    cfg = Config(goal=(7.0, -2.0))
    replay_recording(
        [bag],
        tmp_path / "out",
        NoPeople(),
        model,
        cfg,
        progress=False,
        sink=lambda r: seen.append(r.goal_xy),
    )
    assert all(np.allclose(g, [7.0, -2.0]) for g in seen) and len(seen) == 3
    assert not math.isnan(seen[0][0])


def test_several_recordings_in_parallel(tmp_path, capsys):
    # two spawned processes, each with the real detector (a fork could hang on a lock held by
    # one of this process's threads)
    import socialnav.replay.collection as rp

    a = write_recording(tmp_path / "a", "mcap", n=3)
    b = write_recording(tmp_path / "b.bag", "ros1", n=3)
    out = tmp_path / "out"
    rows = rp.run_replays([a, b], out, jobs=2, progress=False)
    assert [(r["recording"], r["status"], r["frames"]) for r in rows] == [
        ("a", "ok", 3),
        ("b.bag", "ok", 3),
    ]
    assert sorted(p.name for p in out.iterdir()) == ["a", "b.bag", "index.json"]
    assert (out / "a" / "tracks.jsonl").is_file() and (out / "b.bag" / "bag").is_dir()
    assert json.loads((out / "index.json").read_text()) == rows
    table = capsys.readouterr().out
    assert "recording" in table and "b.bag" in table and " ok" in table


def _collection(root):
    """A field collection: two days, a ROS 2 folder, a split ROS 1 recording, a bag alone."""
    for d in ("day1", "day2/deep"):
        (root / d).mkdir(parents=True)
    write_recording(root / "day1" / "run_a", "mcap", n=3)
    write_recording(root / "day1" / "run_b.bag", "ros1", n=2)
    write_recording(root / "day2" / "split_0.bag", "ros1", n=2)
    write_recording(root / "day2" / "split_1.bag", "ros1", n=2, start_ms=1_200)
    write_recording(root / "day2" / "deep" / "late", "sqlite3", n=4)
    (root / "day2" / "notes.txt").write_text("not a recording")
    return root


def test_recordings_are_found_in_a_folder_tree(tmp_path):
    from socialnav.replay.collection import find_recordings

    root = _collection(tmp_path / "recs")
    found = find_recordings([root])
    assert [(f.name, [p.name for p in f.parts]) for f in found] == [
        ("day1/run_b.bag", ["run_b.bag"]),
        ("day1/run_a", ["run_a"]),
        ("day2/split", ["split_0.bag", "split_1.bag"]),  # rosbag record --split: one recording
        ("day2/deep/late", ["late"]),
    ]
    # several paths: each under its own name; the output folder inside the input is not searched
    (root / "out").mkdir()
    write_recording(root / "out" / "old", "mcap", n=1)
    names = [f.name for f in find_recordings([root / "day1", root / "day2"], exclude=root / "out")]
    assert names == ["day1/run_b.bag", "day1/run_a", "day2/split", "day2/deep/late"]
    assert "out/old" not in [f.name for f in find_recordings([root], exclude=root / "out")]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds none"):
        find_recordings([tmp_path / "empty"])


def test_a_folder_replays_into_a_mirrored_tree_and_resumes(tmp_path, monkeypatch, capsys):
    import socialnav.replay.collection as rp
    import socialnav.runtime as runtime

    monkeypatch.setattr(runtime, "make_detector", lambda *a, **k: NoPeople())
    root = _collection(tmp_path / "recs")
    # a damaged recording among them: the others still complete, the run says it failed
    bad = root / "day1" / "broken.bag"
    bad.write_bytes(b"#ROSBAG V2.0\nnot a bag at all")
    out = tmp_path / "out"
    rows = rp.run_replays([root], out, progress=False)
    by = {r["recording"]: r for r in rows}
    assert [r["recording"] for r in rows] == [
        "day1/broken.bag",
        "day1/run_b.bag",
        "day1/run_a",
        "day2/split",
        "day2/deep/late",
    ]
    assert by["day1/broken.bag"]["status"] == "failed" and by["day1/broken.bag"]["error"]
    assert {k: by[k]["frames"] for k in by if k != "day1/broken.bag"} == {
        "day1/run_b.bag": 2,
        "day1/run_a": 3,
        "day2/split": 4,  # both parts of the split recording
        "day2/deep/late": 4,
    }
    for name in ("day1/run_a", "day2/split", "day2/deep/late"):
        assert sorted(p.name for p in (out / name).iterdir()) == [
            "bag",
            "summary.json",
            "tracks.jsonl",
        ]
    assert not (out / "day1" / "broken.bag").exists()  # nothing that looks complete
    index = json.loads((out / "index.json").read_text())
    assert index == rows and index[2]["output"] == str(out / "day1" / "run_a")
    table = capsys.readouterr().out
    assert "failed:" in table and "day2/deep/late" in table
    assert main(["replay", str(root), "--out", str(tmp_path / "cli")]) == 2  # one failed

    # a re-run skips what is complete (tracks untouched) and retries the failure
    stamp = (out / "day1" / "run_a" / "tracks.jsonl").stat().st_mtime_ns
    bad.unlink()
    again = rp.run_replays([root], out, progress=False)
    assert [r["status"] for r in again] == ["done before"] * 4
    assert [r["frames"] for r in again] == [2, 3, 4, 4]
    assert (out / "day1" / "run_a" / "tracks.jsonl").stat().st_mtime_ns == stamp
    forced = rp.run_replays([root], out, force=True, progress=False)
    assert [r["status"] for r in forced] == ["ok"] * 4
    assert (out / "day1" / "run_a" / "tracks.jsonl").stat().st_mtime_ns != stamp


def test_one_recording_replayed_twice_is_done_before(tmp_path, monkeypatch, capsys):
    import socialnav.runtime as runtime

    monkeypatch.setattr(runtime, "make_detector", lambda *a, **k: NoPeople())
    bag = write_recording(tmp_path / "rec", "mcap", n=2)
    assert main(["replay", str(bag), "--out", str(tmp_path / "o")]) == 0
    capsys.readouterr()
    assert main(["replay", str(bag), "--out", str(tmp_path / "o")]) == 0
    assert "done before" in capsys.readouterr().out
    assert not (tmp_path / "o" / "index.json").exists()  # one recording: its outputs alone


def test_table_rows_format():
    from socialnav.replay.collection import format_table

    rows = [
        {
            "recording": "a",
            "status": "ok",
            "duration_s": 24.04,
            "frames": 240,
            "people": 5,
            "fps": 19.87,
        },
        {"recording": "day2/b.bag", "status": "failed", "error": "not a bag"},
    ]
    lines = format_table(rows).splitlines()
    assert lines[0].split() == ["recording", "duration", "s", "frames", "people", "fps", "status"]
    assert lines[2].split() == ["a", "24.0", "240", "5", "19.9", "ok"]
    assert lines[3].split() == ["day2/b.bag", "-", "-", "-", "-", "failed:", "not", "a", "bag"]


def test_real_hsr_recording_with_a_calibration_file(tmp_path, capsys):
    # a real ROS 1 bag without TF: the camera pose from a calibration file; its colour and
    # depth images are 0.28 s apart, so they pair only with a wider tolerance
    from tests.realdata import REAL

    bag = REAL / "hero_rgbd_person_2019-05-03-12-42-30.bag"
    if not bag.is_file():
        pytest.skip("shared/data/real not present")
    calib = str(Path(__file__).parents[1] / "data" / "hsr_head.yaml")
    assert main(["replay", str(bag), "--calib", calib, "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["frames"]["processed"] == 0
    assert summary["skipped"] == {"no depth image within the pairing tolerance": 1}
    out = tmp_path / "b"
    args = ["replay", str(bag), "--calib", calib, "--pair-tolerance", "400", "--out", str(out)]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"]["processed"] == 1 and summary["camera_pose"] == "calibration"
    assert summary["goal"] == "none (no queue can be recognised)"
    (line,) = (out / "tracks.jsonl").read_text().splitlines()
    ranges = [math.hypot(t["x"], t["y"]) for t in json.loads(line)["tracks"]]
    # the person in front: torso depth 1.736 m (tests/data/hsr_people.json) + body radius
    assert min(abs(r - (1.736 + 0.15)) for r in ranges) <= 0.20


def test_goal_outside_the_grid_is_ignored_and_said_once(tmp_path, model, capsys):
    # 40 m away: the network cannot see it; maps as without a goal, the rerun path skipped
    from socialnav.viz.rerun_sink import RerunSink

    bag = write_recording(tmp_path / "rec", "mcap", n=3)
    sink = RerunSink(tmp_path / "r.rrd", "far")
    seen = []
    s = replay_recording(
        [bag],
        tmp_path / "out",
        OnePerson(),
        model,
        Config(goal=(40.0, 40.0), localize=LocalizeConfig(min_valid=4)),
        progress=False,
        sink=lambda r: (seen.append(r.goal_xy), sink(r)),
    )
    sink.close()
    assert seen == [None, None, None]
    assert s["frames_goal_outside_grid"] == 3 and s["frames"]["costmaps"] == 3
    err = capsys.readouterr().err
    assert err.count("outside the 24 m grid: cost maps ignore it") == 1
    assert "the goal (40.0, 40.0) is 56.6 m from the robot" in err  # hypot(40, 40), robot at 0
    near = replay_recording(
        [bag], tmp_path / "near", OnePerson(), model, Config(goal=(5.0, 0.0)), progress=False
    )
    assert near["frames_goal_outside_grid"] == 0


def test_the_robots_heading_is_its_base_frames_not_the_cameras():
    from bags.frames import SensorFrame
    from calib.camera import CameraModel
    from calib.records import RgbdFrame
    from calib.tf import TfBuffer
    from calib.transform import Transform, rpy_to_matrix
    from socialnav.pipeline import _camera_pose, _Warnings

    cam = CameraModel(8, 6, np.array([[5.0, 0, 3.5], [0, 5.0, 2.5], [0, 0, 1]]), [], "none", "c")
    rgbd = RgbdFrame(1_000, np.zeros((6, 8, 3), np.uint8), np.ones((6, 8), np.float32), cam)
    tf = TfBuffer()
    base = Transform(rpy_to_matrix(0.0, 0.0, 2.5), np.array([3.0, -1.0, 0.0]))
    tf.set_transform("odom", "base_footprint", 1_000, base)
    # the head panned 1 rad to the left, the optical frame z forward
    head = rpy_to_matrix(0.0, 0.0, 1.0) @ rpy_to_matrix(-math.pi / 2, 0.0, -math.pi / 2)
    tf.set_transform("base_footprint", "c", 0, Transform(head, np.array([0, 0, 1.0])), static=True)
    warn = _Warnings("test", True, print)
    got = _camera_pose(tf, SensorFrame(rgbd, None, None), None, Config(), "odom", warn)
    assert got is not None and not warn.counts
    world_from_camera, robot_xy, robot_yaw, scan_pose = got
    np.testing.assert_allclose(robot_xy, [3.0, -1.0])
    assert robot_yaw == pytest.approx(2.5) and scan_pose is None
    axis = world_from_camera.rotation[:, 2]  # the camera looks 3.5 rad round, not 2.5
    assert math.atan2(axis[1], axis[0]) == pytest.approx(3.5 - 2 * math.pi)
