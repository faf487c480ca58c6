"""The live node: stream synchronisation, parameters, and a real ROS 1 master end to end."""

import json
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from bags.messages import MessageFactory
from bags.reader import PROFILES, Recording, SyncConfig, typestore_for
from bags.stream import MessageSync
from calib.errors import CalibError
from calib.transform import Transform
from socialnav.cli import main
from socialnav.config import Config, ConfigError, read_config
from tests.bags.conftest import write_recording
from tests.helpers import assert_live_equals_replay
from tests.middleware import start_ros1_master

PLAYER = Path(__file__).parents[2] / "scripts" / "ros1_play.py"


def _debian_ros1() -> bool:
    if not (Path("/usr/bin/rosmaster").exists() and Path("/usr/bin/python3").exists()):
        return False
    probe = "import rosbag, rospy, nav_msgs.msg, sensor_msgs.msg, tf2_msgs.msg"
    return subprocess.run(["/usr/bin/python3", "-c", probe], capture_output=True).returncode == 0


def _messages(bag: Path):
    """(role, message) in recorded order, deserialised by rosbags (as a subscriber gets them)."""
    from rosbags.highlevel import AnyReader

    with Recording([bag]) as rec:
        roles = {getattr(rec.topics, r): r for r in ("rgb", "depth", "camera_info", "scan")}
        roles.update({rec.topics.tf: "tf", rec.topics.tf_static: "tf_static"})
        roles[rec.topics.goal] = "goal"
    ros1 = bag.is_file()
    out = []
    with AnyReader([bag], default_typestore=typestore_for(ros1)) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in roles:
                out.append((roles[conn.topic], reader.deserialize(raw, conn.msgtype)))
    return out


def _frames_of(bag: Path):
    with Recording([bag]) as rec:
        return [
            (f.rgbd.stamp_ns, f.scan and f.scan.stamp_ns, f.rgbd.rgb[0, 0, 0]) for f in rec.frames()
        ]


def test_sync_hands_out_the_frames_a_recording_does(tmp_path):
    bag = write_recording(tmp_path / "rec", "mcap", n=8)
    sync = MessageSync(SyncConfig(), max_wait_s=0.05)
    got = []
    for role, msg in _messages(bag):
        sync.put(role, msg)
        frame = sync.next_frame(0.0)  # processing keeps up: every frame as soon as it is ready
        if frame is not None:
            got.append(frame)
    while (frame := sync.next_frame(0.2)) is not None:  # the last ones, after the wait
        got.append(frame)
    seen = [(f.rgbd.stamp_ns, f.scan and f.scan.stamp_ns, f.rgbd.rgb[0, 0, 0]) for f in got]
    assert seen == _frames_of(bag)
    assert len(seen) == 8 and not sync.skipped
    assert got[-1].goal is not None
    # TF came in as well: the camera pose at the last frame's stamp
    assert sync.tf.lookup("odom", got[-1].rgbd.camera.frame_id, got[-1].rgbd.stamp_ns)


def test_sync_drops_all_but_the_newest_frame_when_behind(tmp_path):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    sync = MessageSync(SyncConfig(), max_wait_s=0.0)
    for role, msg in _messages(bag):
        sync.put(role, msg)
    frame = sync.next_frame(0.0)
    assert frame is not None and frame.rgbd.rgb[0, 0, 0] == 5  # pixel (0, 0) red = frame index
    assert sync.skipped == {"dropped: a newer frame was ready (processing behind the camera)": 5}
    assert sync.next_frame(0.0) is None


def test_sync_waits_for_depth_scan_and_tf(tmp_path):
    bag = write_recording(tmp_path / "rec", "mcap", n=3)
    msgs = _messages(bag)
    sync = MessageSync(SyncConfig(), max_wait_s=10.0)
    first_rgb = next(i for i, (role, _) in enumerate(msgs) if role == "rgb")
    for role, msg in msgs[: first_rgb + 1]:
        sync.put(role, msg)
    t0 = time.monotonic()
    assert sync.next_frame(0.1) is None  # neither its depth nor TF past it has come
    assert time.monotonic() - t0 >= 0.1
    with pytest.raises(ValueError, match="unknown role 'odom'"):
        sync.put("odom", msgs[0][1])


def test_sync_falls_back_to_the_newest_usable_frame(tmp_path):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    msgs = _messages(bag)
    last_depth = max(i for i, (role, _) in enumerate(msgs) if role == "depth")
    sync = MessageSync(SyncConfig(), max_wait_s=0.0)
    for i, (role, msg) in enumerate(msgs):
        if i != last_depth:  # the newest frame has no depth image
            sync.put(role, msg)
    frame = sync.next_frame(0.0)
    assert frame is not None and frame.rgbd.rgb[0, 0, 0] == 4
    assert sync.skipped == {
        "no depth image within the pairing tolerance": 1,
        "dropped: a newer frame was ready (processing behind the camera)": 4,
    }


def test_sync_restarts_when_time_jumps_back(tmp_path):
    late = write_recording(tmp_path / "late", "mcap", n=4, start_ms=100_000)
    early = write_recording(tmp_path / "early", "mcap", n=4, start_ms=1_000)
    sync = MessageSync(SyncConfig(), max_wait_s=0.05)
    got = []
    for role, msg in _messages(late) + _messages(early):  # a bag played in a loop, say
        sync.put(role, msg)
        if (frame := sync.next_frame(0.0)) is not None:
            got.append(frame.rgbd.stamp_ns)
    while (frame := sync.next_frame(0.2)) is not None:
        got.append(frame.rgbd.stamp_ns)
    ms = [g // 1_000_000 for g in got]
    # each frame is handed out once its depth, scan and TF are in: none waits past the jump
    assert ms == [100_000, 100_100, 100_200, 100_300, 1_000, 1_100, 1_200, 1_300]
    assert sync.time_jumps == 1
    assert sync.skipped == {"time jumped back: buffers cleared": 1}
    assert sync.tf.lookup("odom", "cam_optical", got[-1])  # TF of the new time only


def test_sync_keeps_the_new_time_lines_messages_that_came_before_its_first_image(tmp_path):
    # DDS keeps order within a topic, not across: after a jump back the new time line's TF,
    # depth image and scan may all arrive before its first colour image
    late = write_recording(tmp_path / "late", "mcap", n=4, start_ms=100_000)
    early = _messages(write_recording(tmp_path / "early", "mcap", n=4, start_ms=1_000))
    first = next(i for i, (role, _) in enumerate(early) if role == "rgb")
    early.insert(first + 4, early.pop(first))  # after its depth image, the next TF and scan
    assert [r for r, _ in early[first : first + 5]] == ["depth", "tf", "scan", "tf", "rgb"]
    sync = MessageSync(SyncConfig(), max_wait_s=10.0, tf_target="odom")
    got = []
    for role, msg in _messages(late) + early:
        sync.put(role, msg)
        if (frame := sync.next_frame(0.0)) is not None:  # only frames that are decided
            got.append(frame.rgbd.stamp_ns // 1_000_000)
    # every frame as soon as it came, the first of the new time line too: its depth image,
    # scan and TF were kept through the jump
    assert got == [100_000, 100_100, 100_200, 100_300, 1_000, 1_100, 1_200, 1_300]
    assert sync.skipped == {"time jumped back: buffers cleared": 1}
    assert sync.tf.lookup("odom", "cam_optical", 1_000_000_000)
    with pytest.raises(CalibError):
        sync.tf.lookup("odom", "cam_optical", 100_300_000_000)  # the old time line is gone


def test_sync_waits_for_tf_at_the_image_stamp(tmp_path):
    bag = write_recording(tmp_path / "rec", "mcap", n=2)
    msgs = _messages(bag)
    first = next(m for role, m in msgs if role == "rgb")
    s = first.header.stamp.sec * 10**9 + first.header.stamp.nanosec

    def stamp(m):
        return max(t.header.stamp.sec * 10**9 + t.header.stamp.nanosec for t in m.transforms)

    # TF stops before the first image; images and scans run on (and would make it ready), and
    # a map → odom transform is stamped half a second ahead (as amcl does)
    ahead = MessageFactory(typestore_for(False), False).tf(
        [("map", "odom", s + 500_000_000, Transform(np.eye(3), np.zeros(3)))]
    )
    kept = [("tf", ahead)] + [(r, m) for r, m in msgs if r != "tf" or stamp(m) < s]
    for placed_in, expect in (("odom", None), (None, 1)):
        sync = MessageSync(SyncConfig(), max_wait_s=10.0, tf_target=placed_in)
        for role, msg in kept:
            sync.put(role, msg)
        frame = sync.next_frame(0.05)
        got = None if frame is None else int(frame.rgbd.rgb[0, 0, 0])
        # with TF needed, neither frame is ready; without, the newest (its depth and its scan,
        # stamped as the image, are in)
        assert got == expect


def test_params_defaults_overrides_and_errors(tmp_path):
    p = read_config(None)
    assert p == Config()
    assert p.topic_map(ros1=True) == PROFILES["tiago-ros1"]
    assert p.topic_map(ros1=False) == PROFILES["tiago-ros2"]
    f = tmp_path / "p.yaml"
    f.write_text("profile: tiago-ros2\ntopics: {rgb: /cam/image/compressed}\ngoal: [1, 2.5]\n")
    p = read_config(f)
    assert p.topic_map(ros1=True).rgb == "/cam/image/compressed"
    assert p.topic_map(ros1=True).depth == PROFILES["tiago-ros2"].depth
    assert p.goal == (1.0, 2.5)
    # a ROS 2 params file (node name: ros__parameters) is read as well
    f.write_text("socialnav:\n  ros__parameters:\n    every: 3\n    topics: {scan: /scan_raw}\n")
    p = read_config(f)
    assert (p.every, p.topics) == (3, {"scan": "/scan_raw"})
    for text, message in [
        ("imgsz: 300\n", "p.yaml: imgsz: a positive multiple of 32, not 300"),
        ("goal: [1]\n", "goal: [x, y] in metres, not [1]"),
        ("topics: {lidar: /scan}\n", "topics: unknown role 'lidar'"),
        ("topics: {scan: scan}\n", "topics: scan: a topic name starting with '/', not 'scan'"),
        ("topics: [a]\n", "topics: a mapping role → topic, not ['a']"),
        ("colour: /x\n", "unknown parameter 'colour'"),
        ("conf: 1.5\n", "conf: between 0 and 1, not 1.5"),
        ("max_wait_ms: -1\n", "max_wait_ms: a number of milliseconds ≥ 0 (below 1e6), not -1"),
        ("model: /nowhere.safetensors\n", "model: file not found: /nowhere.safetensors"),
        ("[1, 2]\n", "expected a mapping of parameters, got list"),
        ("a: [\n", "not YAML"),
        ("profile: [a]\n", "profile: one of auto, tiago-ros1, tiago-ros2, not ['a']"),
        ("world_frame: ''\n", "world_frame: a non-empty string, not ''"),
        ("model: 5\n", "model: a file name, not 5"),
        ("pair_tolerance_ms: .inf\n", "pair_tolerance_ms: a number of milliseconds ≥ 0 (below"),
        ("goal: [true, false]\n", "goal: [x, y] in metres, not [True, False]"),
        ("every: 2.0\n", "every: an integer ≥ 1, not 2.0"),
        ("device: gpu\n", "device: one of cpu, cuda, cuda:N or auto, not 'gpu'"),
        ("threads: 0\n", "threads: an integer ≥ 1, not 0"),
    ]:
        f.write_text(text)
        with pytest.raises(ConfigError, match=re.escape(message)):
            read_config(f)
    f.write_bytes(b"every: \xff\n")
    with pytest.raises(ConfigError, match="not a text file"):
        read_config(f)


def test_thread_policy_two_detector_streams_sharing_the_cpus_and_threads_overrides(tmp_path):
    from socialnav.runtime import ThreadPolicy, thread_policy

    f = tmp_path / "p.yaml"
    f.write_text("threads: 3\n")
    assert thread_policy(read_config(f), cpus=2) == ThreadPolicy(3, 1, 2, streams=2)
    for cpus, streams, detector in ((1, 1, 1), (2, 2, 1), (8, 2, 2), (16, 2, 4)):
        assert thread_policy(Config(), cpus=cpus) == ThreadPolicy(detector, 1, cpus, streams)
    # one stream (a live node in lockstep): all the CPUs
    assert thread_policy(Config(), cpus=2, streams=1) == ThreadPolicy(2, 1, 2, streams=1)


def test_flags_apply_over_the_params_file(tmp_path, monkeypatch):
    import socialnav.live.node as live

    seen = []
    monkeypatch.setattr(live, "run_live", lambda cfg, **kw: seen.append((cfg, kw)) or _EMPTY)
    f = tmp_path / "p.yaml"
    f.write_text("every: 3\nimgsz: 320\ntopics: {scan: /scan_raw}\n")
    args = ["live", "--ros2", "--params", str(f), "--imgsz", "640", "--topic", "rgb=/c/image"]
    assert main([*args, "--ros-args", "-p", "every:=2"]) == 0
    cfg, kw = seen[0]
    assert (cfg.every, cfg.imgsz) == (3, 640)
    assert cfg.topics == {"scan": "/scan_raw", "rgb": "/c/image"}
    assert kw["ros_args"] == ["--ros-args", "-p", "every:=2"] and kw["ros1"] is False
    # roslaunch's remaps go to ROS 1
    assert main(["live", "--ros1", "__name:=social", "__log:=/tmp/x.log"]) == 0
    assert seen[1][1]["ros_args"] == ["__name:=social", "__log:=/tmp/x.log"]
    assert main(["live", "--ros1", "--threads", "2"]) == 0
    assert (seen[1][0].threads, seen[2][0].threads) == (None, 2)


_EMPTY = {
    "frames": {"processed": 0, "costmaps": 0, "skipped": 0},
    "skipped": {},
    "tracks": 0,
    "tracking_restarts": 0,
    "fps": 0.0,
}


def test_cli_live_bad_input(tmp_path, capsys):
    assert main(["live", "--ros1", "--rerun", "out.txt"]) == 2
    assert "rerun: a .rrd file name or a viewer address" in capsys.readouterr().err
    bad = tmp_path / "p.yaml"
    bad.write_text("every: 0\n")
    assert main(["live", "--ros1", "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("socialnav: error: ") and "every: an integer ≥ 1, not 0" in err
    assert err.count("\n") == 1
    assert main(["live", "--ros1", "--params", str(tmp_path / "none.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["live", "--ros2", "--full-every", "0"]) == 2
    assert "command line: --full-every: an integer ≥ 1, not 0" in capsys.readouterr().err


@pytest.mark.skipif(not _debian_ros1(), reason="Debian's ROS 1 packages (rosmaster, rospy) absent")
def test_cli_live_unreadable_weights(tmp_path):
    # in a process of its own: the node imports rospy (and Debian's path) into its process
    bad = tmp_path / "p.yaml"
    (tmp_path / "w.safetensors").write_text("not weights")
    bad.write_text(f"detector: pytorch\nmodel: {tmp_path / 'w.safetensors'}\n")
    exe = Path(sys.executable).with_name("socialnav")
    r = subprocess.run(
        [str(exe), "live", "--ros1", "--params", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "w.safetensors: not a readable safetensors file" in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


# --------------------------------------------------------------------------- a real ROS 1 master


@pytest.fixture
def ros_master(tmp_path):
    """A real ROS 1 master (Debian's rosmaster) on a port the kernel picks; yields its env."""
    proc, env = start_ros1_master(tmp_path / "log")
    try:
        yield env
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.mark.skipif(not _debian_ros1(), reason="Debian's ROS 1 packages (rosmaster, rospy) absent")
def test_ros1_node_on_a_real_master_matches_the_replay(tmp_path, sprites, ros_master):
    from sampleworld.world import write_sample

    bag = write_sample(tmp_path / "sample.bag", sprites, ros1=True, duration=3.0, progress=False)
    det = {"backend": "pytorch", "imgsz": 320, "fast_imgsz": 320, "full_every": 1}
    params = tmp_path / "params.yaml"
    params.write_text(
        "detector: pytorch\nimgsz: 320\nfast_imgsz: 320\nfull_every: 1\n"
        f"profile: tiago-ros1\nworld_frame: odom\nrerun: {tmp_path / 'live.rrd'}\n"
    )
    exe = Path(sys.executable).with_name("socialnav")
    node = subprocess.Popen(
        [str(exe), "live", "--ros1", "--params", str(params), "--max-frames", "30"],
        env=ros_master,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    out_json = tmp_path / "live.json"
    try:
        player = subprocess.run(
            ["/usr/bin/python3", str(PLAYER), str(bag), str(out_json)],
            env=ros_master,
            capture_output=True,
            text=True,
            timeout=400,
        )
        assert player.returncode == 0, player.stderr[-2000:]
        _, node_err = node.communicate(timeout=60)
    finally:
        if node.poll() is None:
            node.kill()
    assert node.returncode == 0, node_err[-2000:]
    assert "socialnav live: 30 frames processed, 30 cost maps published" in node_err
    live = json.loads(out_json.read_text())
    live_grids, live_people = assert_live_equals_replay(live, bag, tmp_path / "replay", det)
    # the rerun recording holds every frame
    from rerun.chunk import RrdReader

    rows = Counter()
    for chunk in RrdReader(tmp_path / "live.rrd").stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
    assert rows["/world/costmap"] == rows["/world/camera/image"] == 30
    # and the maps are not empty: the queue is there by the end
    assert max(max(v["data"]) for v in live_grids.values()) == 100
    assert len(live_people[max(live_people)]) >= 3
    shutil.rmtree(tmp_path / "replay")


@pytest.mark.skipif(not _debian_ros1(), reason="Debian's ROS 1 packages (rosmaster, rospy) absent")
def test_ros1_node_says_what_it_waits_for_and_stops_cleanly(tmp_path, ros_master):
    params = tmp_path / "params.yaml"
    params.write_text("detector: pytorch\nimgsz: 320\nfull_every: 1\ntopics: {rgb: /nowhere}\n")
    exe = Path(sys.executable).with_name("socialnav")
    log = tmp_path / "node.err"
    with open(log, "w") as err:
        node = subprocess.Popen(
            [str(exe), "live", "--ros1", "--params", str(params)], env=ros_master, stderr=err
        )
        try:
            deadline = time.monotonic() + 120
            while "no frame for 5 s" not in log.read_text() and time.monotonic() < deadline:
                assert node.poll() is None, log.read_text()[-2000:]
                time.sleep(0.2)
            node.terminate()  # as systemd or roslaunch stop it
            assert node.wait(30) == 0
        finally:
            if node.poll() is None:
                node.kill()
    text = log.read_text()
    assert "no frame for 5 s: waiting for /nowhere, /xtion/depth_registered/image_raw" in text
    assert "socialnav live: 0 frames processed, 0 cost maps published, 0 skipped" in text


@pytest.mark.skipif(not _debian_ros1(), reason="Debian's ROS 1 packages (rosmaster, rospy) absent")
def test_ros1_node_exits_with_one_line_when_the_master_goes(tmp_path):
    master, env = start_ros1_master(tmp_path / "log")
    params = tmp_path / "params.yaml"
    params.write_text("detector: pytorch\nimgsz: 320\nfull_every: 1\n")
    exe = Path(sys.executable).with_name("socialnav")
    log = tmp_path / "node.err"
    try:
        with open(log, "w") as err:
            node = subprocess.Popen(
                [str(exe), "live", "--ros1", "--params", str(params)], env=env, stderr=err
            )
            try:
                deadline = time.monotonic() + 120
                while "no frame for 5 s" not in log.read_text() and time.monotonic() < deadline:
                    assert node.poll() is None, log.read_text()[-2000:]
                    time.sleep(0.2)
                master.terminate()
                master.wait(10)
                assert node.wait(60) == 2
            finally:
                if node.poll() is None:
                    node.kill()
    finally:
        if master.poll() is None:
            master.kill()
    last = log.read_text().strip().splitlines()[-1]
    assert last.startswith("socialnav: error: the ROS master went away")
    assert "Traceback" not in log.read_text()


def test_the_live_schedule_halves_the_full_size_rate_when_the_detector_falls_behind(monkeypatch):
    from collections import Counter
    from types import SimpleNamespace

    import socialnav.live.node as live

    clock = [0.0]
    monkeypatch.setattr(live.time, "monotonic", lambda: clock[0])
    detector = SimpleNamespace(every=4)
    proc = SimpleNamespace(stages=SimpleNamespace(seconds={"detect": 0.0}), counts=Counter())
    said: list[str] = []
    mw = SimpleNamespace(info=said.append)
    schedule = live._Schedule(detector, proc, mw)

    def frames(n: int, detect_s: float, period_s: float = 0.1) -> None:
        for _ in range(n):
            clock[0] += period_s
            proc.counts["processed"] += 1
            proc.stages.seconds["detect"] += detect_s
            stamp = round(clock[0] * 1e9)
            schedule(SimpleNamespace(frame=SimpleNamespace(rgbd=SimpleNamespace(stamp_ns=stamp))))

    frames(25, 0.05)  # half the period: kept
    assert detector.every == 4 and not said
    frames(25, 0.09)  # 90 % now: the full size half as often
    assert detector.every == 8
    # the window of frames 22–41: 4 at 50 % and 16 at 90 %, 82 % on average
    assert said == [
        "socialnav: the detector took 82 % of the camera's period: the full image size now "
        "every 8 frames"
    ]
    frames(200, 0.095)
    assert detector.every == 16  # at most every 16th frame
    frames(50, 0.02)  # 20 %: back, but never beyond the configured 4
    assert detector.every == 4
    frames(25, 0.02)
    assert detector.every == 4
    assert schedule.summary() == {"full_every": {"configured": 4, "range": [4, 16], "changes": 4}}
