"""The live nodes on their real middleware: how many camera frames get a cost map, how late.

    .venv/bin/python scripts/bench_live.py --ros1|--ros2 [--rate HZ] [--minutes M]
                                           [--params FILE] [--json OUT]

ROS 1: a real master (Debian's rosmaster), ``socialnav live --ros1`` and a player publishing the
ROS 1 sample recording on its clock, as a robot would (``scripts/ros1_play.py --realtime``).
ROS 2: ``socialnav live --ros2`` on Fast DDS in a private network namespace and
``scripts/ros2_play.py --realtime`` beside it. The sample is written with its camera at
``--rate`` Hz (default 10; TF at 20 Hz, a scan 37 ms after each image) and played
``--minutes`` long (looped; ROS 2: the time going on across loops as a robot's clock does,
``ros2_play.py --continuous``; ROS 1: each loop the time jumps back and the tracks restart).

Reports the share of images that got a cost map, cost maps per second, the latency from
publishing a colour image to receiving its cost map (median, 95th percentile, max; per minute
for long runs) and the node's memory (RSS) at the first and the last minute.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.middleware import (  # noqa: E402 - the repository root first
    in_network_of,
    in_private_network,
    ros2_env,
    ros2_python,
    start_ros1_master,
)


def _sample(ros1: bool, rate: float, tmp: Path) -> Path:
    from sampleworld.sprites import person_sprites
    from sampleworld.world import write_sample
    from socialnav.demo import sample_recording

    if rate == 10.0:
        return sample_recording(ros1=ros1)
    out = tmp / ("sample.bag" if ros1 else "sample")
    return write_sample(out, person_sprites(), ros1=ros1, rate=rate, progress=False)


def _rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return math.nan


def main() -> None:
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO
    ap = argparse.ArgumentParser(description=__doc__)
    mw = ap.add_mutually_exclusive_group(required=True)
    mw.add_argument("--ros1", action="store_true")
    mw.add_argument("--ros2", action="store_true")
    ap.add_argument("--rate", type=float, default=10.0, help="camera rate [Hz] (default 10)")
    ap.add_argument("--minutes", type=float, default=0.0, help="play this long (default: once)")
    ap.add_argument("--params", help="the node's parameters file (default: its defaults)")
    ap.add_argument("--json", type=Path, help="also write the player's record here (ros2_play.py)")
    args = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        bag = _sample(args.ros1, args.rate, tmp)
        repeat = max(1, math.ceil(args.minutes * 60 / 24.5))  # the sample is 24 s
        node_args = ["live", "--ros1" if args.ros1 else "--ros2"]
        node_args += ["--params", args.params] if args.params else []
        out = tmp / "live.json"
        if args.ros1:
            master, env = start_ros1_master(tmp / "log")
            node_cmd = [str(Path(sys.executable).with_name("socialnav")), *node_args]
            player = ["/usr/bin/python3", str(ROOT / "scripts" / "ros1_play.py")]
        else:
            py = ros2_python()
            if py is None:
                sys.exit("no ROS 2 environment: make ros2")
            master, env = None, ros2_env(tmp / "log")
            node_cmd = in_private_network([str(py), "-m", "socialnav", *node_args])
            player = [str(py), str(ROOT / "scripts" / "ros2_play.py")]
        play = [*player, str(bag), str(out), "--realtime", "--repeat", str(repeat)]
        play += ["--continuous"] if args.ros2 and repeat > 1 else []
        node = subprocess.Popen(node_cmd, env=env, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        err_lines: list[str] = []
        reader = threading.Thread(target=lambda: err_lines.extend(node.stderr), daemon=True)
        reader.start()
        rss: list[tuple[float, float]] = []
        stop = threading.Event()

        def sample_rss() -> None:
            t0 = time.monotonic()
            while not stop.wait(5.0):
                rss.append((time.monotonic() - t0, _rss_mib(node.pid)))

        threading.Thread(target=sample_rss, daemon=True).start()
        try:
            if args.ros2:
                play = in_network_of(node.pid, play)
            subprocess.run(play, env=env, check=True, timeout=600 + 70 * repeat * 24, cwd=ROOT)
        finally:
            stop.set()
            node.terminate()
            node.wait(60)
            reader.join(10)
            if master is not None:
                master.terminate()
        r = json.loads(out.read_text())
        if args.json:
            args.json.write_text(out.read_text())
    summary = [line.strip() for line in err_lines if "socialnav live:" in line]
    keys = [str(k) for k in r["images"]]  # "STAMP", or "LOOP:STAMP" when looped
    stamps = np.array([int(k.rsplit(":", 1)[-1]) for k in keys])
    got = [k for k in keys if k in r["received"]]
    lat = np.array([r["received"][k] - r["sent"][k] for k in got]) * 1e3
    first = stamps[[k.split(":")[0] == "0" for k in keys]] if repeat > 1 else stamps
    one_loop = (first.max() - first.min()) / 1e9 + 1 / args.rate
    print(f"middleware: {'ROS 1 (rosmaster, rospy)' if args.ros1 else 'ROS 2 (rclpy, Fast DDS)'}")
    print(f"recording: {bag.name}, camera at {args.rate:g} Hz, played {repeat} time(s)")
    share = 100 * len(got) / len(keys)
    print(f"cost maps received: {len(got)} of {len(keys)} images ({share:.1f} %)")
    print(f"cost maps per second of camera time: {len(got) / (one_loop * repeat):.2f}")
    print(
        f"latency image → cost map [ms]: median {np.median(lat):.0f}, "
        f"95th percentile {np.percentile(lat, 95):.0f}, max {lat.max():.0f}"
    )
    if repeat > 1:  # by the minute an image was sent: the share of that minute's images
        sent = np.array([r["sent"][k] for k in keys])
        mapped = np.array([k in r["received"] for k in keys])
        t = sent - sent.min()
        t_got = t[mapped]
        for m in range(int(t.max() // 60) + 1):
            images = (t >= 60 * m) & (t < 60 * (m + 1))
            sel = (t_got >= 60 * m) & (t_got < 60 * (m + 1))
            if sel.sum():
                print(
                    f"  minute {m + 1}: {sel.sum()} of {images.sum()} images mapped "
                    f"({100 * sel.sum() / images.sum():.1f} %), median {np.median(lat[sel]):.0f} ms"
                )
    if rss:
        first = [v for t, v in rss if t < 60] or [rss[0][1]]
        last = [v for t, v in rss if t >= rss[-1][0] - 60]
        print(f"node memory (RSS) [MiB]: first minute {max(first):.0f}, last {max(last):.0f}")
    print(*summary, sep="\n")


if __name__ == "__main__":
    main()
