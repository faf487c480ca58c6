"""The ROS 1 node live: how many frames of a 10 Hz camera get a cost map, and how late.

    .venv/bin/python scripts/bench_live.py [--params FILE] [--bag FILE.bag]

Starts a real ROS 1 master (Debian's rosmaster), ``socialnav live --ros1`` and a player that
publishes the ROS 1 sample recording (24 s, 10 Hz) on the bag's clock, as a robot would
(``scripts/ros1_play.py --realtime``). Reports the frames that got a cost map, the node's frame
rate, and the latency from publishing a colour image to receiving its cost map (the node waits
for TF and scans 150 ms past an image before it processes it, as the replay does; that wait is
part of the latency).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from socialnav.demo import sample_recording
from tests.middleware import start_ros1_master

PLAYER = Path(__file__).with_name("ros1_play.py")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", help="the node's parameters file (default: its defaults)")
    ap.add_argument("--bag", help="a ROS 1 recording with the tiago-ros1 topics")
    args = ap.parse_args()
    bag = Path(args.bag) if args.bag else sample_recording(ros1=True)
    with tempfile.TemporaryDirectory() as tmp:
        master, env = start_ros1_master(Path(tmp) / "log")
        cmd = [str(Path(sys.executable).with_name("socialnav")), "live", "--ros1"]
        if args.params:
            cmd += ["--params", args.params]
        node = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
        out = Path(tmp) / "live.json"
        try:
            subprocess.run(
                ["/usr/bin/python3", str(PLAYER), str(bag), str(out), "--realtime"],
                env=env,
                check=True,
                timeout=600,
            )
        finally:
            node.terminate()
            _, err = node.communicate(timeout=60)
            master.terminate()
        r = json.loads(out.read_text())
    summary = [line for line in err.splitlines() if line.startswith("socialnav live:")]
    images = r["images"]
    got = [s for s in images if str(s) in r["received"]]
    lat = np.array([r["received"][str(s)] - r["sent"][str(s)] for s in got]) * 1e3
    span = (images[-1] - images[0]) / 1e9
    print(f"recording: {bag} ({len(images)} images over {span:.1f} s)")
    share = 100 * len(got) / len(images)
    print(f"cost maps received: {len(got)} of {len(images)} frames ({share:.1f} %)")
    print(f"cost maps per second of camera time: {len(got) / span:.2f}")
    print(
        f"latency image → cost map [ms]: median {np.median(lat):.0f}, "
        f"95th percentile {np.percentile(lat, 95):.0f}, max {lat.max():.0f}"
    )
    print(*summary, sep="\n")


if __name__ == "__main__":
    main()
