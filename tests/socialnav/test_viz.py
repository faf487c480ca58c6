"""The rerun recording, read back with the SDK."""

from collections import Counter

from costmap.model import load_model
from perception.localize import LocalizeConfig
from socialnav.config import Config
from socialnav.pipeline import replay_recording
from socialnav.viz import RerunSink
from tests.bags.conftest import write_recording
from tests.socialnav.test_replay import OnePerson


def test_rerun_recording_has_the_entities_on_ros_time(tmp_path):
    from rerun.chunk import RrdReader

    bag = write_recording(tmp_path / "rec", "mcap", n=5)
    rrd = tmp_path / "replay.rrd"
    sink = RerunSink(rrd, "test")
    cfg = Config(localize=LocalizeConfig(min_valid=4))
    replay_recording(
        [bag], tmp_path / "out", OnePerson(), load_model(), cfg, progress=False, sink=sink
    )
    sink.close()
    assert rrd.is_file() and not (tmp_path / ".replay.rrd.partial").exists()
    rows: Counter[str] = Counter()
    timelines = set()
    for chunk in RrdReader(rrd).stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
        if not chunk.is_static:
            timelines.update(chunk.timeline_names)
    assert "ros_time" in timelines
    for entity in (
        "/world/robot",
        "/world/camera/image",
        "/world/camera/depth",
        "/world/camera/detections",
        "/world/tracks",
        "/world/memories",
        "/world/costmap",
        "/costmap",
        "/world/goal",
    ):
        assert rows[entity] >= 3, entity  # one row per frame (the goal arrives at frame 2)
    assert rows["/world/camera/image"] == 5 and rows["/world/costmap"] == 5
    assert rows["/world/scan"] == 0  # its frame ("laser") is not in this recording's TF


def test_rerun_missing_folder_is_created(tmp_path):
    sink = RerunSink(tmp_path / "a" / "b.rrd")
    sink.close()
    assert (tmp_path / "a" / "b.rrd").is_file()


def test_rerun_streams_to_a_running_viewer(tmp_path):
    # a viewer stand-in: the rerun binary as a server on loopback saving what it receives
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    from rerun.chunk import RrdReader

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    exe = Path(sys.executable).with_name("rerun")
    got = tmp_path / "received.rrd"
    env = {"HOME": str(tmp_path), "PATH": "/usr/bin:/bin", "RERUN_ANALYTICS": "0"}
    server = subprocess.Popen(
        [str(exe), "--port", str(port), "--save", str(got)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until it listens
            with socket.socket() as c:
                if c.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert server.poll() is None, server.stderr.read().decode()[-2000:]
            time.sleep(0.1)
        bag = write_recording(tmp_path / "rec", "mcap", n=4)
        sink = RerunSink(None, "live", url=f"rerun+http://127.0.0.1:{port}/proxy")
        cfg = Config(localize=LocalizeConfig(min_valid=4))
        replay_recording(
            [bag], tmp_path / "out", OnePerson(), load_model(), cfg, progress=False, sink=sink
        )
        sink.close()
        time.sleep(1.0)
    finally:
        # the rerun script runs the viewer binary as its child: end the session it leads
        import os
        import signal

        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(10)
    rows: Counter[str] = Counter()
    for chunk in RrdReader(got).stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
    assert rows["/world/costmap"] == 4 and rows["/world/camera/image"] == 4
