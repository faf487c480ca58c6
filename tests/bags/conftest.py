"""Tiny recordings written with rosbags in tmp_path (no binary fixtures in the repo)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bags.messages import MessageFactory
from bags.reader import typestore_for
from calib.camera import CameraModel
from calib.records import Scan
from calib.transform import Transform

CAM = CameraModel(
    8, 6, np.array([[10.0, 0, 4], [0, 10, 3], [0, 0, 1]]), [], "plumb_bob", "cam_optical"
)
MS = 1_000_000


def write_recording(
    path: Path,
    storage: str,
    *,
    n: int = 5,
    depth_offset_ns: int = 2 * MS,
    ros2_names: bool = True,
    start_ms: int = 1_000,
    tf: bool = True,
    stamps_ms: list[int] | None = None,
    compression: str | None = None,
    chunk_bytes: int | None = None,
) -> Path:
    """n RGB-D frames at 10 Hz from ``start_ms``, camera_info first, TF, scans at 20 Hz, a goal.

    storage: "mcap", "sqlite3" or "ros1". Pixel (0, 0) of frame k holds red = k, depth = 1 + k.
    tf: write TF (static and dynamic). stamps_ms: header stamps of the images instead of 10 Hz
    (written in this order, e.g. going backwards or repeated). compression ("bz2", "lz4") and
    chunk_bytes (chunk size) for ROS 1.
    """
    ros1 = storage == "ros1"
    store = typestore_for(ros1)
    f = MessageFactory(store, ros1)
    pre = "/head_front_camera" if ros2_names else "/xtion"
    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
        if compression:
            writer.set_compression(Writer.CompressionFormat[compression.upper()])
        if chunk_bytes:
            writer.chunk_threshold = chunk_bytes
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
    with writer:

        def conn(topic, msg):
            return writer.add_connection(topic, msg.__msgtype__, typestore=store)

        t0 = start_ms * MS
        info = f.camera_info(t0, CAM)
        c_info = conn(f"{pre}/rgb/camera_info", info)
        writer.write(c_info, t0, f.serialize(info))
        static = f.tf(
            [("base_footprint", "cam_optical", t0, Transform(np.eye(3), np.array([0, 0, 1.0])))]
        )
        c_static = conn("/tf_static", static)
        if tf:
            writer.write(c_static, t0, f.serialize(static))
        c_tf = c_rgb = c_depth = c_scan = None
        for k in range(2 * n + 2):
            t = t0 + k * 50 * MS
            tf_msg = f.tf(
                [("odom", "base_footprint", t, Transform(np.eye(3), np.array([0.1 * k, 0, 0])))]
            )
            if tf:
                c_tf = c_tf or conn("/tf", tf_msg)
                writer.write(c_tf, t, f.serialize(tf_msg))
            sc = f.scan(Scan(t, "laser", -1.0, 0.5, np.full(5, 2.0 + k, np.float32), 0.05, 25.0))
            c_scan = c_scan or conn("/scan", sc)
            writer.write(c_scan, t + MS, f.serialize(sc))
            if k % 2 == 0 and k // 2 < n:
                i = k // 2
                ts = t if stamps_ms is None else stamps_ms[i] * MS
                rgb = np.zeros((6, 8, 3), np.uint8)
                rgb[0, 0, 0] = i
                img = f.image(ts, "cam_optical", rgb, "rgb8")
                c_rgb = c_rgb or conn(f"{pre}/rgb/image_raw", img)
                writer.write(c_rgb, t + 3 * MS, f.serialize(img))
                d = np.full((6, 8), 1.0 + i, np.float32)
                dep = f.image(ts + depth_offset_ns, "cam_optical", d, "32FC1")
                c_depth = c_depth or conn(f"{pre}/depth_registered/image_raw", dep)
                writer.write(c_depth, t + 4 * MS, f.serialize(dep))
            if k == 3:
                goal = f.pose_stamped(t, "odom", Transform(np.eye(3), np.array([4.0, 1.0, 0.0])))
                writer.write(
                    conn("/goal_pose" if ros2_names else "/move_base_simple/goal", goal),
                    t,
                    f.serialize(goal),
                )
    return path


@pytest.fixture(params=["mcap", "sqlite3", "ros1"])
def recording(request, tmp_path):
    name = "rec.bag" if request.param == "ros1" else "rec"
    return write_recording(tmp_path / name, request.param), request.param
