"""Test infrastructure for the real middleware: a ROS 1 master, a private network for DDS.

Used by the tests and by ``scripts/bench_live.py``; not part of the product.
"""

from __future__ import annotations

import os
import subprocess
import time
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
