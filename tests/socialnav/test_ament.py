"""The ament_python package: ``colcon build`` (colcon-core and colcon-ros from PyPI, in the ROS 2
environment) makes the install space ``ros2 run socialnav live`` and ``ros2 launch socialnav
socialnav.launch.py`` look in, and its ``live`` runs the node on the ROS 2 wheels."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.middleware import ROOT, in_private_network, private_network_works, ros2_python

PY = ros2_python()
COLCON = PY.with_name("colcon") if PY is not None else None
pytestmark = pytest.mark.skipif(
    COLCON is None or not COLCON.exists(), reason="no ROS 2 environment with colcon (make ros2)"
)


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("ws")
    cmd = [str(COLCON), "--log-base", "log", "build", "--base-paths", str(ROOT)]
    r = subprocess.run(
        [*cmd, "--build-base", "build", "--install-base", "install"],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "Finished <<< socialnav" in r.stdout
    return ws / "install"


def _env(install: Path) -> dict[str, str]:
    """As ``source install/setup.bash`` sets it: the install space first."""
    site = install / "socialnav" / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(install / "socialnav")
    env["PYTHONPATH"] = str(site / "site-packages")
    env["PATH"] = f"{install / 'socialnav' / 'bin'}:{PY.parent}:{env['PATH']}"
    return env


def test_colcon_installs_what_ros2_run_and_launch_look_up(install):
    prefix = install / "socialnav"
    share = prefix / "share" / "socialnav"
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    assert (index / "socialnav").is_file()
    assert (share / "package.xml").read_text() == (ROOT / "package.xml").read_text()
    assert (share / "launch" / "socialnav.launch.py").is_file()
    assert sorted(p.name for p in (share / "config").iterdir()) == sorted(
        p.name for p in (ROOT / "config").iterdir()
    )
    live = prefix / "lib" / "socialnav" / "live"  # ros2 run's executable
    assert live.is_file() and os.access(live, os.X_OK)
    assert (prefix / "bin" / "socialnav").is_file()  # the launch file's default executable
    # ament_index finds the package the way ros2 run / ros2 launch do, and the launch file's
    # configs lie beside it; Python imports the installed copy
    probe = (
        "from ament_index_python.packages import get_package_share_directory as d; "
        "import socialnav; print(d('socialnav')); print(socialnav.__file__)"
    )
    r = subprocess.run(
        [str(PY), "-c", probe],
        env=_env(install),
        cwd=install,  # not the repository, which python -c would import from
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    found, module = r.stdout.split()
    assert Path(found) == share
    assert Path(module).is_relative_to(prefix)


@pytest.mark.skipif(not private_network_works(), reason="cannot make a network namespace")
def test_the_installed_live_runs_the_ros2_node(install):
    # the node is created on rclpy and reads its ROS parameters, then stops on the bad one
    live = install / "socialnav" / "lib" / "socialnav" / "live"
    r = subprocess.run(
        in_private_network([str(live), "--ros-args", "-p", "imgsz:=300"]),
        env=_env(install),
        cwd=install,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        "socialnav: error: ROS parameters: imgsz: a positive multiple of 32, not 300"
    )
