"""The launch files and the configs: the node's TIAGo params files, the Nav2 and move_base social
layers, the ROS 2 launch file's command, and Debian's roslaunch running launch/socialnav.launch."""

import importlib.util
import os
import py_compile
import signal
import socket
import subprocess
import sys
import time
import types
import xml.etree.ElementTree as ET
import xmlrpc.client
from pathlib import Path

import pytest
import yaml

from bags.reader import PROFILES

ROOT = Path(__file__).parents[2]
CONFIG = ROOT / "config"
LAUNCH = ROOT / "launch"
ROSLAUNCH = Path("/usr/bin/roslaunch")
NODE_PARAMS = {"tiago_ros1.yaml": "tiago-ros1", "tiago_ros2.yaml": "tiago-ros2"}


def _read_node_params(path: Path):
    """The node's parameters from a params file, validated as the node does (raises on a bad
    key or value)."""
    try:
        from socialnav.config import read_config
    except ImportError:  # before the options moved to socialnav.config
        from socialnav.live.node import read_params as read_config
    return read_config(path)


def _debian_roslaunch() -> bool:
    if not (ROSLAUNCH.exists() and Path("/usr/bin/python3").exists()):
        return False
    probe = "import roslaunch, rospy, nav_msgs.msg, sensor_msgs.msg, tf2_msgs.msg"
    return subprocess.run(["/usr/bin/python3", "-c", probe], capture_output=True).returncode == 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --------------------------------------------------------------------------------- the configs


def test_every_config_is_a_yaml_mapping():
    files = sorted(CONFIG.glob("*.yaml"))
    assert {f.name for f in files} >= {
        *NODE_PARAMS,
        "nav2_social_costmap.yaml",
        "move_base_social_costmap.yaml",
    }
    for f in files:
        assert isinstance(yaml.safe_load(f.read_text()), dict), f


@pytest.mark.parametrize("name", sorted(NODE_PARAMS))
def test_node_params_files_are_accepted(name):
    p = _read_node_params(CONFIG / name)
    profile = PROFILES[NODE_PARAMS[name]]
    assert p.profile == NODE_PARAMS[name]
    assert p.topics and all(getattr(profile, role) == t for role, t in p.topics.items())
    assert (p.world_frame, p.robot_frame) == ("odom", "base_footprint")
    assert p.costmap_topic == "/social_costmap"


def test_nav2_local_costmap_takes_the_social_map_graded():
    doc = yaml.safe_load((CONFIG / "nav2_social_costmap.yaml").read_text())
    ros = doc["local_costmap"]["local_costmap"]["ros__parameters"]
    assert (ros["global_frame"], ros["robot_base_frame"]) == ("odom", "base_footprint")
    assert ros["rolling_window"] is True
    # Nav2's StaticLayer reads these from the costmap, not from the layer
    assert ros["trinary_costmap"] is False
    assert ros["lethal_cost_threshold"] == 100 and ros["use_maximum"] is True
    assert ros["plugins"][0] == "social_layer" and all(p in ros for p in ros["plugins"])
    layer = ros["social_layer"]
    assert layer["plugin"] == "nav2_costmap_2d::StaticLayer"
    assert layer["map_topic"] == _read_node_params(CONFIG / "tiago_ros2.yaml").costmap_topic
    assert layer["map_subscribe_transient_local"] is True
    assert layer["subscribe_to_updates"] is False
    assert not {"trinary_costmap", "lethal_cost_threshold", "use_maximum"} & set(layer)


def test_move_base_local_costmap_takes_the_social_map_graded():
    doc = yaml.safe_load((CONFIG / "move_base_social_costmap.yaml").read_text())
    local = doc["local_costmap"]
    assert (local["global_frame"], local["robot_base_frame"]) == ("odom", "base_footprint")
    assert local["rolling_window"] is True
    plugins = {p["name"]: p["type"] for p in local["plugins"]}
    assert local["plugins"][0]["name"] == "social_layer" and all(n in local for n in plugins)
    assert plugins["social_layer"] == "costmap_2d::StaticLayer"
    # costmap_2d's StaticLayer reads these from its own namespace
    layer = local["social_layer"]
    assert layer["map_topic"] == _read_node_params(CONFIG / "tiago_ros1.yaml").costmap_topic
    assert layer["trinary_costmap"] is False and layer["use_maximum"] is True
    assert layer["lethal_cost_threshold"] == 100 and layer["track_unknown_space"] is False


# ---------------------------------------------------------------------------- the launch files


def test_roslaunch_file_defaults():
    root = ET.parse(LAUNCH / "socialnav.launch").getroot()
    args = {a.get("name"): a.get("default") for a in root.iter("arg")}
    assert args["params"] == "$(dirname)/../config/tiago_ros1.yaml"
    assert (LAUNCH / "../config/tiago_ros1.yaml").is_file()
    assert args["socialnav"] == "socialnav"
    (node,) = root.iter("node")
    assert node.get("output") == "$(arg output)" and args["output"] == "screen"
    assert "live --ros1 --params" in node.get("launch-prefix")


def _fake_launch(monkeypatch) -> tuple[type, type]:
    """Stand-ins for ROS 2's launch package (not installable here): they record their arguments."""

    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    declare = type("DeclareLaunchArgument", (Action,), {})
    execute = type("ExecuteProcess", (Action,), {})
    mods = {
        name: types.ModuleType(name)
        for name in ("launch", "launch.actions", "launch.substitutions")
    }
    mods["launch"].LaunchDescription = list
    mods["launch"].actions = mods["launch.actions"]
    mods["launch"].substitutions = mods["launch.substitutions"]
    mods["launch.actions"].DeclareLaunchArgument = declare
    mods["launch.actions"].ExecuteProcess = execute
    mods["launch.substitutions"].LaunchConfiguration = lambda name: f"<{name}>"
    mods["launch.substitutions"].EnvironmentVariable = lambda name, default_value: (
        f"${{{name}:-{default_value}}}"
    )
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    return declare, execute


def test_ros2_launch_file_runs_the_node_with_its_ros_args(tmp_path, monkeypatch):
    path = LAUNCH / "socialnav.launch.py"
    py_compile.compile(str(path), cfile=str(tmp_path / "launch.pyc"), doraise=True)
    declare, execute = _fake_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location("socialnav_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description()
    args = {e.args[0]: e.kwargs["default_value"] for e in entities if isinstance(e, declare)}
    assert Path(args["params"]) == CONFIG / "tiago_ros2.yaml"
    assert args == {
        "params": args["params"],
        "socialnav": "socialnav",
        "node_name": "socialnav",
        "use_sim_time": "false",
        "lifecycle": "autostart",
        "fastdds_profile": f"${{FASTDDS_DEFAULT_PROFILES_FILE:-{CONFIG / 'fastdds_live.xml'}}}",
    }
    assert (CONFIG / "fastdds_live.xml").is_file()
    from socialnav.live.protocol import LIFECYCLE

    (lifecycle,) = [e for e in entities if isinstance(e, declare) and e.args[0] == "lifecycle"]
    assert sorted(lifecycle.kwargs["choices"]) == sorted(LIFECYCLE)  # the node's modes
    (proc,) = [e for e in entities if isinstance(e, execute)]
    cmd = ["".join(c) if isinstance(c, list) else c for c in proc.kwargs["cmd"]]
    assert cmd == [
        "<socialnav>",
        "live",
        "--ros2",
        "--lifecycle",
        "<lifecycle>",
        "--params",
        "<params>",
        "--ros-args",
        "-r",
        "__node:=<node_name>",
        "-p",
        "use_sim_time:=<use_sim_time>",
    ]
    assert proc.kwargs["output"] == "screen"
    assert proc.kwargs["additional_env"] == {"FASTDDS_DEFAULT_PROFILES_FILE": "<fastdds_profile>"}


@pytest.mark.skipif(
    not _debian_roslaunch(),
    reason="Debian's roslaunch (python3-roslaunch) or its ROS 1 packages absent",
)
def test_roslaunch_starts_the_node_and_stops_it_on_sigint(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("detector: pytorch\nimgsz: 320\nfull_every: 1\ntopics: {rgb: /nowhere}\n")
    port = _free_port()  # roslaunch starts its own master there
    env = dict(os.environ)
    env.pop("ROS_HOSTNAME", None)
    env.update(
        ROS_HOME=str(tmp_path / "home"),
        ROS_LOG_DIR=str(tmp_path / "log"),
        ROS_IP="127.0.0.1",
        ROS_MASTER_URI=f"http://127.0.0.1:{port}/",
    )
    exe = Path(sys.executable).with_name("socialnav")  # roslaunch runs on Debian's Python
    out = tmp_path / "roslaunch.out"
    cmd = [
        str(ROSLAUNCH),
        "-p",
        str(port),
        str(LAUNCH / "socialnav.launch"),
        f"params:={params}",
        f"socialnav:={exe}",
    ]
    with open(out, "w") as f:
        proc = subprocess.Popen(
            cmd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            deadline = time.monotonic() + 120
            while "no frame for 5 s: waiting for /nowhere" not in (text := out.read_text()):
                assert proc.poll() is None, text[-3000:]
                assert "process has died" not in text, text[-3000:]
                assert time.monotonic() < deadline, text[-3000:]
                time.sleep(0.2)
            # roslaunch's __name:= reached rospy: the node is registered under the launch's name
            master = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
            code, _, node_uri = master.lookupNode("/test_launch", "/socialnav")
            assert code == 1 and node_uri, text[-3000:]
            os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in roslaunch's terminal
            assert proc.wait(30) == 0
        finally:
            if proc.poll() is None:  # a failed check: roslaunch still has to stop its master
                os.killpg(proc.pid, signal.SIGINT)
                try:
                    proc.wait(30)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(10)
    text = out.read_text()
    assert "process[socialnav-" in text  # the node roslaunch started, named socialnav
    assert "socialnav live: 0 frames processed, 0 cost maps published" in text, text[-3000:]
    assert "escalating to SIGTERM" not in text and "process has died" not in text
