"""Test infrastructure for the real middleware: a ROS 1 master, a private network for DDS.

Used by the tests and by ``scripts/bench_live.py``; not part of the product.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["MiddlewareError", "start_ros1_master"]


class MiddlewareError(Exception):
    """The middleware could not be started."""


def start_ros1_master(
    log_dir: Path, timeout: float = 30.0
) -> tuple[subprocess.Popen[bytes], dict[str, str]]:
    """Start Debian's ``rosmaster --core`` on a port the kernel picks, on the loopback.

    For tests and benchmarks. Returns the process (terminate it when done) and an environment
    for its clients (``ROS_MASTER_URI``, ``ROS_IP``, logs under ``log_dir``).

    Raises:
        MiddlewareError: rosmaster is not installed or did not start within ``timeout`` seconds.
    """
    exe = Path("/usr/bin/rosmaster")
    if not exe.exists():
        msg = "rosmaster not found (Debian: apt install python3-rosmaster)"
        raise MiddlewareError(msg)
    log_dir = Path(log_dir)
    env = dict(os.environ)
    env.update(ROS_LOG_DIR=str(log_dir), ROS_HOME=str(log_dir / "home"), ROS_IP="127.0.0.1")
    env.pop("ROS_MASTER_URI", None)
    (log_dir / "master.log").unlink(missing_ok=True)  # rosmaster appends: no stale port
    proc = subprocess.Popen(
        ["/usr/bin/python3", str(exe), "--core", "-p", "0"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    log = log_dir / "master.log"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        for line in log.read_text().splitlines() if log.exists() else []:
            # "Master initialized: port[0], uri[http://HOST:PORT/]"
            if "Master initialized" in line and "uri[" in line:
                port = line.split("uri[")[1].rstrip("]/").rsplit(":", 1)[1]
                env["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}/"
                return proc, env
        time.sleep(0.05)
    proc.terminate()
    proc.wait(10)
    msg = f"rosmaster did not start within {timeout:g} s (log: {log})"
    raise MiddlewareError(msg)


# --------------------------------------------------------------------------- ROS 2 on a private DDS

ROOT = Path(__file__).resolve().parents[1]
#: The ROS 2 environment ``make ros2`` builds (its own venv over the project's: the ROS 2
#: message packages share names with Debian's ROS 1 ones, so they cannot share a venv).
ROS2_VENV = ROOT / ".venv-ros2"


def ros2_python() -> Path | None:
    """The Python with rclpy and tf2_msgs (``make ros2``), or None."""
    py = Path(os.environ.get("SOCIALNAV_ROS2_PYTHON", ROS2_VENV / "bin" / "python"))
    if not py.exists():
        return None
    probe = "import rclpy, socialnav; from tf2_msgs.msg import TFMessage"
    ok = subprocess.run([str(py), "-c", probe], capture_output=True, timeout=120).returncode == 0
    return py if ok else None


def ros2_env(log_dir: Path) -> dict[str, str]:
    """Environment for DDS peers that find only each other: discovery on the namespace's
    loopback (UDP), data over TCP and shared memory (Fast DDS's ``LARGE_DATA`` transports,
    made for camera images: over UDP, 900 kB images overflow the socket buffers and the reliable
    repairs stall every stream, TF too, for up to a second; scripts/bench_live.py --ros2 got a
    cost map for 92.9 % of the frames with the default transports, 94.6 % with shared memory
    alone, 100 % with LARGE_DATA), and ``config/fastdds_live.xml`` (reliable writers'
    heartbeat every 100 ms instead of 3 s: a sample lost in shared memory held its topic back
    until the next heartbeat; the 5-minute benchmark went from 77–96 % of the frames to 99.8–100 %).
    Peers in other namespaces never discover these, so they never share memory either. A
    ``FASTDDS_BUILTIN_TRANSPORTS`` or ``FASTDDS_DEFAULT_PROFILES_FILE`` already set is kept."""
    env = dict(os.environ)
    env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "LARGE_DATA")
    env.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", str(ROOT / "config" / "fastdds_live.xml"))
    env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(log_dir),
        ROS_HOME=str(log_dir / "home"),
        RCUTILS_COLORIZED_OUTPUT="0",
        PYTHONUNBUFFERED="1",
    )
    return env


def in_private_network(cmd: list[str]) -> list[str]:
    """``cmd`` in a new network namespace with only loopback up: DDS discovery stays on this
    machine. The process started is ``cmd`` itself (exec), so it can be ended by its id."""
    return ["unshare", "-n", "--", "bash", "-c", 'ip link set lo up && exec "$@"', "netns", *cmd]


def in_network_of(pid: int, cmd: list[str], timeout: float = 30.0) -> list[str]:
    """``cmd`` in the network namespace of process ``pid`` (started by ``in_private_network``),
    once that process is in its namespace with loopback up: until ``unshare`` and the shell
    have exec'd it, ``pid`` is still in this machine's network, which a peer must never join.

    Raises:
        MiddlewareError: the process did not get there within ``timeout`` seconds.
    """
    ours = os.readlink("/proc/self/ns/net")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            theirs = os.readlink(f"/proc/{pid}/ns/net")
            argv0 = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
        except OSError:
            break  # it ended
        if theirs != ours and Path(argv0.decode()).name not in ("unshare", "bash"):
            return ["nsenter", f"--net=/proc/{pid}/ns/net", "--", *cmd]
        time.sleep(0.02)
    msg = f"process {pid} is not in a private network namespace"
    raise MiddlewareError(msg)


def private_network_works() -> bool:
    """Whether this machine lets us make network namespaces (root, or user namespaces)."""
    try:
        r = subprocess.run(in_private_network(["true"]), capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


#: Ray on loopback inside a private network namespace: no usage stats, no token to set up.
RAY_ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}


@contextmanager
def ray_head(
    port: int, temp: Path, cpus: int = 2, env: dict[str, str] | None = None
) -> Iterator[subprocess.Popen]:
    """A one-node Ray cluster (``ray start --head --block``) on 127.0.0.1:``port`` in a network
    namespace of its own, ready when entered; ended by the process group of that process (it
    holds every Ray process). ``temp`` must be a short path (Ray's socket paths are limited);
    ``env``: its environment (default ``RAY_ENV``: no token authentication).

    Raises:
        RuntimeError: Ray did not start within two minutes (with the end of its log).
    """
    ray = Path(sys.executable).parent / "ray"
    cmd = [
        str(ray),
        "start",
        "--head",
        "--block",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        f"--num-cpus={cpus}",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp}",
    ]
    env = RAY_ENV if env is None else env
    log_path = Path(temp) / "head.log"
    with open(log_path, "w") as log:
        head = subprocess.Popen(
            in_private_network(cmd),
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
        try:
            probe = in_network_of(head.pid, [str(ray), "status", f"--address=127.0.0.1:{port}"])
            deadline = time.monotonic() + 120
            while subprocess.run(probe, capture_output=True, env=env).returncode != 0:
                if head.poll() is not None or time.monotonic() > deadline:
                    msg = "ray start failed: " + log_path.read_text()[-2000:]
                    raise RuntimeError(msg)
                time.sleep(1)
            yield head
        finally:
            try:
                os.killpg(head.pid, signal.SIGTERM)
                head.wait(30)
            except ProcessLookupError:  # it had ended (a failed start)
                pass
            except subprocess.TimeoutExpired:
                os.killpg(head.pid, signal.SIGKILL)
                head.wait()
