"""Benchmark reading + decoding + synchronising raw 640×480 RGB-D recordings.

    .venv/bin/python scripts/bench_bags.py [--frames 150] [--storage mcap|sqlite3|ros1]

Writes a recording of raw rgb8 + 32FC1 (ROS 2) or 16UC1 (ROS 1) frames at 30 Hz with camera info,
TF and scans into a temporary folder, then times ``Recording.frames()`` over it.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bags.messages import MessageFactory
from bags.reader import Recording, typestore_for
from calib.camera import CameraModel
from calib.records import Scan
from calib.transform import Transform

CAM = CameraModel(
    640,
    480,
    np.array([[522.0, 0, 320.5], [0, 522.0, 240.5], [0, 0, 1]]),
    [],
    "plumb_bob",
    "xtion_rgb_optical_frame",
)


def write(path: Path, storage: str, n: int) -> None:
    ros1 = storage == "ros1"
    store = typestore_for(ros1)
    f = MessageFactory(store, ros1)
    if ros1:
        from rosbags.rosbag1 import Writer

        w = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        w = Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage.upper()))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    depth_m = rng.uniform(0.5, 6.0, (480, 640)).astype(np.float32)
    depth = (depth_m * 1000).astype(np.uint16) if ros1 else depth_m
    enc = "16UC1" if ros1 else "32FC1"
    with w:
        conns: dict[str, object] = {}

        def put(topic: str, t: int, msg: object) -> None:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=store)
            w.write(conns[topic], t, f.serialize(msg))

        for k in range(n):
            t = 1_000_000_000 + k * 33_333_333
            put("/xtion/rgb/camera_info", t, f.camera_info(t, CAM))
            put("/tf", t, f.tf([("odom", "base_footprint", t, Transform.identity())]))
            put("/xtion/rgb/image_raw", t, f.image(t, CAM.frame_id, rgb, "rgb8"))
            put("/xtion/depth_registered/image_raw", t, f.image(t, CAM.frame_id, depth, enc))
            if k % 3 == 0:
                scan = Scan(
                    t, "base_laser_link", -1.9, 0.0058, np.full(666, 5.0, np.float32), 0.05, 25
                )
                put("/scan", t, f.scan(scan))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--storage", choices=["mcap", "sqlite3", "ros1"], default="mcap")
    args = ap.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / ("bench.bag" if args.storage == "ros1" else "bench")
        write(path, args.storage, args.frames)
        t0 = time.perf_counter()
        with Recording([path]) as rec:
            n = sum(1 for _ in rec.frames())
        dt = time.perf_counter() - t0
    print(
        f"{args.storage}: {n} RGB-D pairs (640×480 raw) read, decoded and synchronised "
        f"in {dt:.2f} s: {n / dt:.0f} pairs/s"
    )


if __name__ == "__main__":
    main()
