"""ROS 2 in its environment (`make ros2`: .venv-ros2, over the project's .venv): rclpy and the
message packages import, and two processes exchange TF and a latched OccupancyGrid over a real
DDS (Fast DDS, UDP on loopback) inside a private network namespace, so that nothing reaches the
machine's network.

Run as a script, this file is one side of that exchange: `python test_ros2_env.py pub|sub`.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve()
IMPORTS = (
    "import rclpy; from tf2_msgs.msg import TFMessage; from nav_msgs.msg import OccupancyGrid; "
    "from sensor_msgs.msg import Image, CompressedImage, CameraInfo, LaserScan; "
    "from geometry_msgs.msg import PoseArray, PoseStamped, TransformStamped; "
    "from rosgraph_msgs.msg import Clock"
)
# tf2_msgs/msg/TFMessage's type hash in ROS 2 Kilted (the real package's, which ours must equal)
TF_HASH = "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
GRID_TOPIC = "/social_costmap"
DDS_ENV = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    # /dev/shm is shared with the host: keep Fast DDS on UDP, which the namespace isolates
    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
}


def _grid_cells():
    import numpy as np

    return ((np.arange(120 * 120) % 102) - 1).astype(np.int8)  # -1 (unknown) .. 100


@pytest.fixture(scope="module")
def rclpy_env() -> str:
    """The ROS 2 environment's Python."""
    from tests.middleware import ROS2_VENV

    py = ROS2_VENV / "bin" / "python"
    if not py.exists():
        pytest.skip(f"no ROS 2 environment ({ROS2_VENV}); `make ros2` makes it")
    probe = subprocess.run([str(py), "-c", IMPORTS], capture_output=True, text=True)
    if probe.returncode == 0:
        return str(py)
    why = (probe.stderr.strip().splitlines() or ["?"])[-1]
    if (ROS2_VENV / ".ros2-installed").exists():
        pytest.fail(f"`make ros2` installed ROS 2 into {ROS2_VENV}, but it does not import: {why}")
    pytest.skip(f"ROS 2 (rclpy) not importable ({why}); `make ros2` installs it")


@pytest.fixture(scope="module")
def netns() -> list[str]:
    """The command that runs a program in a private network namespace (unshare -n as root,
    else in a user namespace of its own)."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare (util-linux) for a private network namespace")
    for cmd in (["unshare", "-n"], ["unshare", "-r", "-n"]):
        if subprocess.run([*cmd, "true"], capture_output=True).returncode == 0:
            return cmd
    pytest.skip("unshare -n / -rn not permitted here (no private network namespace)")
    return []  # unreachable


def test_the_ros2_packages_import(rclpy_env):
    out = subprocess.run(
        [rclpy_env, "-c", IMPORTS + "; import numpy; print(numpy.__file__)"],
        capture_output=True,
        text=True,
        check=True,
    )
    # the wheels' start-up hook must leave the project's own packages in place: numpy is the
    # project environment's (the ROS 2 one adds the ROS packages in front of it)
    assert Path(out.stdout.strip()).is_relative_to(sys.prefix)


def test_tf_and_a_latched_grid_cross_a_real_dds(tmp_path, rclpy_env, netns):
    env = {**os.environ, **DDS_ENV, "ROS_LOG_DIR": str(tmp_path / "log")}
    env.pop("ROS_LOCALHOST_ONLY", None)
    # the publisher publishes the grid once and says "ready"; only then does the subscriber start,
    # so the grid can only reach it as transient-local (latched) data
    shell = (
        '"$0" "$1" pub >"$2/pub.out" 2>&1 & p=$!; echo "$p"; '
        'i=0; until grep -q ready "$2/pub.out" 2>/dev/null; do '
        'kill -0 "$p" && [ $((i += 1)) -lt 200 ] || exit 3; sleep 0.05; done; '
        '"$0" "$1" sub >"$2/sub.out" 2>&1 & echo "$!"; wait'
    )
    ns = subprocess.Popen(
        [*netns, "bash", "-c", shell, rclpy_env, str(HERE), str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    pids: list[int] = []
    try:
        pids.append(int(ns.stdout.readline()))
        sub_line = ns.stdout.readline()
        assert sub_line, f"the publisher was not ready in 10 s: {_tail(tmp_path / 'pub.out')}"
        pids.append(int(sub_line))
        deadline = time.monotonic() + 15
        while _alive(pids[1]) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pids[1]), f"no messages in 15 s: {_tail(tmp_path / 'sub.out')}"
        os.kill(pids[0], signal.SIGTERM)
        assert ns.wait(timeout=10) == 0, _tail(tmp_path / "pub.out")
    finally:
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        if ns.poll() is None:
            os.kill(ns.pid, signal.SIGKILL)
        ns.wait()
        ns.stdout.close()

    got = json.loads((tmp_path / "sub.out").read_text().strip().splitlines()[-1])
    assert {"tf", "grid"} <= got.keys(), f"the subscriber got only {got}"
    assert got["tf"] == {"frame": "odom", "child": "base_footprint", "w": 1.0}
    assert got["grid"] == {"frame": "odom", "size": [120, 120], "resolution": 0.2, "cells_ok": True}
    assert got["tf_type_hashes"] == [TF_HASH]
    pub = (tmp_path / "pub.out").read_text()
    assert "stopped on SIGTERM" in pub, pub


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _tail(path: Path) -> str:
    return path.read_text()[-2000:] if path.exists() else f"({path.name} not written)"


# ---- the two sides, run as `python test_ros2_env.py pub|sub` inside the namespace ----


def _loopback_up() -> None:
    """`ip link set lo up` without iproute2 (SIOCGIFFLAGS / SIOCSIFFLAGS on lo)."""
    import fcntl
    import socket
    import struct

    get_flags, set_flags, iff_up, ifreq = 0x8913, 0x8914, 0x1, "16sH22x"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        flags = struct.unpack(ifreq, fcntl.ioctl(s, get_flags, struct.pack(ifreq, b"lo", 0)))[1]
        if not flags & iff_up:
            fcntl.ioctl(s, set_flags, struct.pack(ifreq, b"lo", flags | iff_up))


def _latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def _publish() -> None:
    import threading

    import rclpy
    from geometry_msgs.msg import TransformStamped
    from nav_msgs.msg import OccupancyGrid
    from rclpy.signals import SignalHandlerOptions
    from tf2_msgs.msg import TFMessage

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("socialnav_test_publisher")
    tf_pub = node.create_publisher(TFMessage, "/tf", 10)  # reliable, volatile (as tf2 does)
    grid_pub = node.create_publisher(OccupancyGrid, GRID_TOPIC, _latched())
    grid = OccupancyGrid()
    grid.header.frame_id = "odom"
    grid.header.stamp = node.get_clock().now().to_msg()
    grid.info.width = grid.info.height = 120
    grid.info.resolution = 0.2
    grid.info.origin.position.x = grid.info.origin.position.y = -12.0
    grid.info.origin.orientation.w = 1.0
    grid.data = _grid_cells().tobytes()
    grid_pub.publish(grid)
    print("ready", flush=True)
    n = 0
    while not stop.wait(0.05):
        t = TransformStamped()
        t.header.stamp = node.get_clock().now().to_msg()
        t.header.frame_id, t.child_frame_id = "odom", "base_footprint"
        t.transform.translation.x = 0.01 * n
        t.transform.rotation.w = 1.0
        tf_pub.publish(TFMessage(transforms=[t]))
        n += 1
    node.destroy_node()
    rclpy.try_shutdown()
    print(f"stopped on SIGTERM after {n} TF messages", flush=True)


def _subscribe() -> None:
    import numpy as np
    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from rclpy.qos import qos_profile_sensor_data
    from tf2_msgs.msg import TFMessage

    rclpy.init()
    node = rclpy.create_node("socialnav_test_subscriber")
    got: dict = {}

    def on_tf(msg: TFMessage) -> None:
        t = msg.transforms[0]
        got["tf"] = {
            "frame": t.header.frame_id,
            "child": t.child_frame_id,
            "w": t.transform.rotation.w,
        }

    def on_grid(msg: OccupancyGrid) -> None:
        cells = np.frombuffer(msg.data, dtype=np.int8)
        got["grid"] = {
            "frame": msg.header.frame_id,
            "size": [msg.info.width, msg.info.height],
            "resolution": round(msg.info.resolution, 6),
            "cells_ok": bool(np.array_equal(cells, _grid_cells())),
        }

    # best effort (sensor data) matches the reliable TF publisher too
    node.create_subscription(TFMessage, "/tf", on_tf, qos_profile_sensor_data)
    node.create_subscription(OccupancyGrid, GRID_TOPIC, on_grid, _latched())
    deadline = time.monotonic() + 12
    while ("tf" not in got or "grid" not in got) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    got["tf_type_hashes"] = [
        i.topic_type_hash.value.hex() for i in node.get_publishers_info_by_topic("/tf")
    ]
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(got), flush=True)


if __name__ == "__main__":
    _loopback_up()
    {"pub": _publish, "sub": _subscribe}[sys.argv[1]]()
