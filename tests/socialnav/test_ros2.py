"""The ROS 2 node on a real DDS (Fast DDS from the rclpy wheels, ``make ros2``), in a private
network namespace: end to end against the replay, parameters the ROS 2 way, and faults."""

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import assert_live_equals_replay
from tests.middleware import (
    ROOT,
    in_network_of,
    in_private_network,
    private_network_works,
    ros2_env,
    ros2_python,
)

PY = ros2_python()
PLAYER = ROOT / "scripts" / "ros2_play.py"
LIFECYCLE = ROOT / "scripts" / "ros2_lifecycle.py"
pytestmark = [
    pytest.mark.skipif(PY is None, reason="no ROS 2 environment (make ros2: rclpy, tf2_msgs)"),
    pytest.mark.skipif(not private_network_works(), reason="cannot make a network namespace"),
]
FAST = "detector: pytorch\nimgsz: 320\nfast_imgsz: 320\nfull_every: 1\n"
# lockstep play decides every frame from the stamps alone; a long wait keeps a DDS stall (a
# reliable repair) from handing a frame out undecided
LOCKSTEP = "max_wait_ms: 10000\n"


class Node:
    """``socialnav live --ros2`` in a network namespace of its own; players join it."""

    def __init__(self, tmp: Path, args: list[str]) -> None:
        self.env = ros2_env(tmp / "log")
        self.log = tmp / "node.err"
        self._err = open(self.log, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            in_private_network([str(PY), "-m", "socialnav", "live", "--ros2", *args]),
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=self._err,
            cwd=ROOT,
        )

    def peer(self, script: Path, *args: str, timeout: float) -> subprocess.CompletedProcess:
        """``script`` run by the ROS 2 Python in the node's network."""
        return subprocess.run(
            in_network_of(self.proc.pid, [str(PY), str(script), *args]),
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def play(self, bag: Path, out: Path, *args: str, timeout: float = 400) -> dict:
        r = self.peer(PLAYER, str(bag), str(out), *args, timeout=timeout)
        assert r.returncode == 0, r.stderr[-3000:] + self.text()[-3000:]
        return json.loads(out.read_text())

    def unheard(self, bag: Path, wait_s: float = 5.0) -> bool:
        """Whether a player finds no subscriber to the sensors' topics within ``wait_s``."""
        r = self.peer(PLAYER, str(bag), "/dev/null", "--timeout", str(wait_s), timeout=120)
        return r.returncode == 1 and r.stderr.strip() == "the node never subscribed"

    def lifecycle(self, *steps: str) -> list[tuple[str, bool, str]]:
        """Steps of scripts/ros2_lifecycle.py (the lifecycle_msgs services, as a lifecycle
        manager calls them): (step, succeeded, the state after) each."""
        out = self.log.with_name("lifecycle.json")
        r = self.peer(LIFECYCLE, "/socialnav", *steps, "--json", str(out), timeout=300)
        assert r.returncode in (0, 1), r.stderr[-3000:] + self.text()[-3000:]
        return [(x["step"], x["ok"], x["state"]) for x in json.loads(out.read_text())]

    def text(self) -> str:
        return self.log.read_text()

    def wait_for(self, needle: str, timeout: float = 120) -> None:
        deadline = time.monotonic() + timeout
        while needle not in self.text():
            assert self.proc.poll() is None, self.text()[-3000:]
            assert time.monotonic() < deadline, self.text()[-3000:]
            time.sleep(0.2)

    def stop(self, timeout: float = 60) -> int:
        """SIGTERM (as systemd or ros2 launch stop it), then the exit status."""
        try:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGTERM)
            return self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self._err.close()


@pytest.fixture(scope="module")
def sample2(tmp_path_factory, sprites):
    """A 3 s ROS 2 sample recording (10 Hz)."""
    from sampleworld.world import write_sample

    path = tmp_path_factory.mktemp("ros2") / "sample"
    return write_sample(path, sprites, duration=3.0, progress=False)


def test_ros2_node_on_a_real_dds_matches_the_replay(tmp_path, sample2):
    det = {"backend": "pytorch", "imgsz": 320, "fast_imgsz": 320, "full_every": 1}
    params = tmp_path / "params.yaml"
    params.write_text(FAST + LOCKSTEP + f"rerun: {tmp_path / 'live.rrd'}\n")
    node = Node(tmp_path, ["--params", str(params), "--max-frames", "30"])
    try:
        live = node.play(sample2, tmp_path / "live.json")
        assert node.proc.wait(60) == 0, node.text()[-3000:]
    finally:
        node.stop()
    text = node.text()
    assert "socialnav live: 30 frames processed, 30 cost maps published, 0 skipped" in text
    live_grids, live_people = assert_live_equals_replay(live, sample2, tmp_path / "replay", det)
    # the people published are the replay's confirmed and remembered tracks
    lines = [
        json.loads(x) for x in (tmp_path / "replay" / "tracks.jsonl").read_text().split("\n") if x
    ]
    last = lines[-1]
    tracked = np.array(
        [[t["x"], t["y"]] for t in last["tracks"] if t["state"] != "tentative"]
    ).reshape(-1, 2)
    np.testing.assert_allclose(live_people[last["stamp_ns"]], tracked, atol=1e-3)
    assert len(tracked) >= 3 and max(max(v["data"]) for v in live_grids.values()) == 100
    from collections import Counter

    from rerun.chunk import RrdReader

    rows = Counter()
    for chunk in RrdReader(tmp_path / "live.rrd").stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
    assert rows["/world/costmap"] == 30


def test_ros2_lifecycle_node_configures_activates_deactivates_and_shuts_down(tmp_path, sample2):
    # managed: configure checks the parameters (a bad one fails it; set right, it succeeds) and
    # loads; nothing is subscribed or published before activate; active, the maps are the
    # replay's cell for cell; deactivated, it processes nothing; shutdown ends the process
    det = {"backend": "pytorch", "imgsz": 320, "fast_imgsz": 320, "full_every": 1}
    params = tmp_path / "params.yaml"
    params.write_text(FAST + LOCKSTEP)
    args = ["--lifecycle", "managed", "--params", str(params), "--ros-args", "-p", "detector:=x"]
    node = Node(tmp_path, args)
    try:
        node.wait_for("a managed node, unconfigured: waiting for configure")
        assert node.lifecycle(
            "state", "activate", "configure", "detector=pytorch", "configure"
        ) == [
            ("state", True, "unconfigured"),
            ("activate", False, "unconfigured"),  # not from unconfigured
            ("configure", False, "unconfigured"),
            ("detector=pytorch", True, "unconfigured"),
            ("configure", True, "inactive"),
        ]
        assert "socialnav: configure failed: ROS parameters: detector: one of" in node.text()
        assert node.unheard(sample2)  # configured, inactive: nothing subscribed
        assert node.lifecycle("activate") == [("activate", True, "active")]
        live = node.play(sample2, tmp_path / "live.json")
        assert node.lifecycle("deactivate") == [("deactivate", True, "inactive")]
        assert node.unheard(sample2)
        assert node.lifecycle("cleanup", "activate", "shutdown") == [
            ("cleanup", True, "unconfigured"),
            ("activate", False, "unconfigured"),
            ("shutdown", True, "finalized"),
        ]
        assert node.proc.wait(60) == 0, node.text()[-3000:]
    finally:
        node.stop()
    assert_live_equals_replay(live, sample2, tmp_path / "replay", det)
    text = node.text()
    assert "socialnav: deactivated: unsubscribed, publishing nothing" in text
    assert "socialnav live: 30 frames processed, 30 cost maps published, 0 skipped" in text


def test_ros2_lifecycle_autostart_configures_and_activates_itself(tmp_path, sample2):
    params = tmp_path / "params.yaml"
    params.write_text(FAST + LOCKSTEP)
    node = Node(tmp_path, ["--lifecycle", "autostart", "--params", str(params)])
    try:
        node.wait_for("socialnav: configured")
        assert node.lifecycle("state") == [("state", True, "active")]
        live = node.play(sample2, tmp_path / "live.json")
        assert sorted(int(k) for k in live["costmaps"]) == live["images"]
        assert node.stop() == 0  # SIGTERM while active: a clean stop with the summary
    finally:
        node.stop()
    assert "socialnav live: 30 frames processed, 30 cost maps published" in node.text()


def test_ros2_parameters_and_params_file(tmp_path, sample2):
    # -p and --params-file (node: ros__parameters:) apply over --params; bad values: one line
    bad = Node(tmp_path, ["--ros-args", "-p", "imgsz:=300"])
    assert bad.proc.wait(60) == 2
    err = bad.text()
    bad.stop()
    assert err.strip() == (
        "socialnav: error: ROS parameters: imgsz: a positive multiple of 32, not 300"
    )
    unknown = Node(tmp_path, ["--ros-args", "-p", "colour:=red"])
    assert unknown.proc.wait(60) == 2
    assert "ROS parameters: unknown parameter 'colour'" in unknown.text()
    unknown.stop()
    params = tmp_path / "p.yaml"
    params.write_text(FAST + "every: 5\n")
    ros = tmp_path / "nav.yaml"
    ros.write_text("socialnav:\n  ros__parameters:\n    every: 2\n    use_sim_time: true\n")
    node = Node(
        tmp_path,
        ["--params", str(params), "--max-frames", "10", "--ros-args", "--params-file", str(ros)],
    )
    try:
        node.play(sample2, tmp_path / "live.json", "--realtime")
        assert node.proc.wait(60) == 0, node.text()[-3000:]
    finally:
        node.stop()
    # every: 2 from the ROS params file won over the 5 of --params: 5 maps of 10 frames
    assert "10 frames processed, 5 cost maps published" in node.text()


def test_ros2_peer_restarts_and_camera_stops(tmp_path, sprites):
    from sampleworld.world import write_sample

    bag = write_sample(tmp_path / "s8", sprites, duration=8.0, progress=False)
    params = tmp_path / "p.yaml"
    params.write_text(FAST)
    node = Node(tmp_path, ["--params", str(params)])
    try:
        # a camera that stops for 6 s while TF and the lidar go on, played as from a robot
        first = node.play(bag, tmp_path / "a.json", "--realtime", "--drop-camera", "1.5:7.5")
        node.wait_for("frames again; publishing resumes", timeout=10)
        # the player restarts (a new DDS participant), its time starting again
        second = node.play(bag, tmp_path / "b.json", "--realtime", "--skip", "/tf_static")
        # played twice, its time going on (a robot's clock): one restart at its start, none
        # at the seam, and every frame of the second loop mapped
        third = node.play(bag, tmp_path / "c.json", "--repeat", "2", "--continuous")
    finally:
        code = node.stop()
    text = node.text()
    assert code == 0, text[-3000:]
    assert "no frame for 5 s: waiting for /head_front_camera/rgb/image_raw" in text
    assert "time jumped back: buffers cleared" in text
    after = [s for s in first["images"] if s >= first["images"][0] + 7.5e9]
    # publishing resumed (in real time some frames may be skipped: at least half get a map)
    assert after and sum(str(s) in first["received"] for s in after) >= len(after) / 2
    # the static TF was kept (without it no frame could be placed: none would get a map); how
    # many get one in real time is the benchmark's business (DDS stalls skip some)
    assert len(second["received"]) >= 0.5 * len(second["images"])
    loop2 = [k for k in third["images"] if k.startswith("1:")]
    assert len(loop2) == len(third["images"]) // 2 and all(k in third["received"] for k in loop2)
    stamps = [int(k.split(":")[1]) for k in third["images"]]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # the seam too
    # the camera's period at the seam, and one more: the sample's TF starts a period before
    # its camera, and the next loop's TF must come after this one's
    assert stamps[len(loop2)] - stamps[len(loop2) - 1] == 2 * 10**8
    m = re.search(r"socialnav live: (\d+) frames processed.* (\d+) tracking restarts", text)
    assert m is not None and int(m[2]) == 2
    ids = re.search(r"(\d+) people tracked", text)
    assert ids is not None and int(ids[1]) <= 2 * 9  # never more ids than people, per restart


def test_ros2_node_takes_tf_from_a_best_effort_publisher(tmp_path, sample2):
    # /tf is subscribed best effort: it matches a best-effort TF publisher (a reliable reader
    # would not: the player would wait for a subscriber forever) as well as a reliable one
    params = tmp_path / "p.yaml"
    params.write_text(FAST + LOCKSTEP)
    node = Node(tmp_path, ["--params", str(params), "--max-frames", "30"])  # all of sample2
    try:
        live = node.play(sample2, tmp_path / "a.json", "--tf-best-effort", "--timeout", "60")
        assert node.proc.wait(60) == 0, node.text()[-3000:]
    finally:
        node.stop()
    assert "socialnav live: 30 frames processed, 30 cost maps published, 0 skipped" in node.text()
    assert len(live["costmaps"]) == 30


def test_ros2_missing_tf_is_said_once(tmp_path, sample2):
    params = tmp_path / "p.yaml"
    params.write_text(FAST + "world_frame: map\nmax_wait_ms: 100\n")
    node = Node(tmp_path, ["--params", str(params)])
    try:
        node.play(sample2, tmp_path / "a.json", "--realtime")
    finally:
        code = node.stop()
    text = node.text()
    assert code == 0, text[-3000:]
    reason = "no camera pose: "
    assert text.count(reason) == 1 + text.count("socialnav live:")  # told once, then the summary
    assert re.search(r"0 frames processed, 0 cost maps published, \d+ skipped", text)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))


def test_player_restamps_headers_and_tf_in_place_of_their_stamps():
    import importlib.util

    from bags.reader import typestore_for

    spec = importlib.util.spec_from_file_location("ros2_play", PLAYER)
    play = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(play)
    ts = typestore_for(False)
    Time, Header = ts.types["builtin_interfaces/msg/Time"], ts.types["std_msgs/msg/Header"]
    Image = ts.types["sensor_msgs/msg/Image"]
    img = Image(
        Header(Time(7, 900_000_000), "cam"), 1, 3, "rgb8", 0, 3, np.arange(3, dtype=np.uint8)
    )
    raw = bytes(ts.serialize_cdr(img, "sensor_msgs/msg/Image"))
    out = ts.deserialize_cdr(
        play._restamp("sensor_msgs/msg/Image", raw, 2_300_000_000, ts), "sensor_msgs/msg/Image"
    )
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (10, 200_000_000)  # carried
    assert out.header.frame_id == "cam" and out.data.tolist() == [0, 1, 2]
    TS = ts.types["geometry_msgs/msg/TransformStamped"]
    Tr, V, Q = (ts.types[f"geometry_msgs/msg/{n}"] for n in ("Transform", "Vector3", "Quaternion"))
    tf = ts.types["tf2_msgs/msg/TFMessage"](
        [
            TS(Header(Time(s, 0), "odom"), "base", Tr(V(1.0, 2.0, 0.0), Q(0.0, 0.0, 0.0, 1.0)))
            for s in (3, 4)
        ]
    )
    raw = bytes(ts.serialize_cdr(tf, "tf2_msgs/msg/TFMessage"))
    out = ts.deserialize_cdr(
        play._restamp("tf2_msgs/msg/TFMessage", raw, 5 * 10**9, ts), "tf2_msgs/msg/TFMessage"
    )
    assert [t.header.stamp.sec for t in out.transforms] == [8, 9]
    assert out.transforms[1].transform.translation.y == 2.0
    Float = ts.types["std_msgs/msg/Float64"]  # no header: left as it is
    raw = bytes(ts.serialize_cdr(Float(1.5), "std_msgs/msg/Float64"))
    assert play._restamp("std_msgs/msg/Float64", raw, 10**9, ts) == raw
