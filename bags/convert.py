"""Message → record conversion, duck-typed: the same functions serve rosbags, rospy and rclpy.

Field names differ between ROS 1 and ROS 2 (``K``/``k``, ``secs``/``sec``); both are accepted.
Every function raises ``DecodeError`` with a short reason for a malformed message, which the
caller counts and skips.
"""

from __future__ import annotations

import struct
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from bags.errors import DecodeError
from calib.camera import CameraModel
from calib.errors import CalibError
from calib.records import Scan
from calib.transform import Transform

__all__ = [
    "camera_info_to_model",
    "compressed_bytes_to_rgb",
    "compressed_depth_to_array",
    "depth_to_array",
    "image_to_rgb",
    "pose_stamped_to_goal",
    "scan_to_record",
    "stamp_ns",
    "tf_to_transforms",
]


def _field(msg: Any, *names: str) -> Any:
    for n in names:
        if hasattr(msg, n):
            return getattr(msg, n)
    msg_ = f"message has none of the fields {', '.join(names)}"
    raise DecodeError(msg_)


def stamp_ns(header: Any) -> int:
    """Header (or a Time) → integer nanoseconds."""
    t = getattr(header, "stamp", header)
    return int(_field(t, "sec", "secs")) * 1_000_000_000 + int(_field(t, "nanosec", "nsecs"))


def _raw(msg: Any, dtype: npt.DTypeLike, channels: int) -> np.ndarray:
    """Pixels of an Image as (H, W, channels), honouring ``step`` padding and endianness."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    item = np.dtype(dtype).itemsize
    data = np.frombuffer(
        bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data, dtype=np.uint8
    )
    if h <= 0 or w <= 0:
        msg_ = f"empty image {w}×{h}"
        raise DecodeError(msg_)
    if step < w * channels * item:
        msg_ = f"step {step} too small for {w} px × {channels} × {item} B"
        raise DecodeError(msg_)
    if data.size < h * step:
        msg_ = f"data has {data.size} bytes, expected {h * step} ({h} rows × step {step})"
        raise DecodeError(msg_)
    dt = np.dtype(dtype).newbyteorder(">" if getattr(msg, "is_bigendian", 0) else "<")
    if step == w * channels * item and dt.isnative:  # no padding, native order: one copy
        return data[: h * step].view(dt).reshape(h, w, channels).copy()
    rows = data[: h * step].reshape(h, step)[:, : w * channels * item]
    # one copy: contiguous rows in the message's byte order, then native order in place of it
    pixels = np.ascontiguousarray(rows).view(dt).reshape(h, w, channels)
    return np.array(pixels, dtype=np.dtype(dtype).newbyteorder("="))


def image_to_rgb(msg: Any) -> np.ndarray:
    """sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8) → (H, W, 3) uint8 RGB."""
    enc = str(msg.encoding).lower()
    if enc in ("rgb8", "bgr8"):
        a = _raw(msg, np.uint8, 3)
        return a if enc == "rgb8" else a[..., ::-1].copy()
    if enc in ("rgba8", "bgra8"):
        a = _raw(msg, np.uint8, 4)[..., :3]
        return a.copy() if enc == "rgba8" else a[..., ::-1].copy()
    if enc in ("mono8", "8uc1"):
        return np.repeat(_raw(msg, np.uint8, 1), 3, axis=2)
    msg_ = f"unsupported colour encoding {msg.encoding!r}"
    raise DecodeError(msg_)


def depth_to_array(msg: Any) -> np.ndarray:
    """Depth Image → (H, W) float32 [m], NaN invalid: 16UC1 in mm (0 invalid), 32FC1 in m."""
    enc = str(msg.encoding).upper()
    if enc in ("16UC1", "MONO16"):
        mm = _raw(msg, np.uint16, 1)[..., 0]
        out = mm.astype(np.float32)
        out /= 1000.0
        out[mm == 0] = np.nan
        return out
    if enc == "32FC1":
        m = _raw(msg, np.float32, 1)[..., 0].astype(np.float32)
        m[~np.isfinite(m) | (m <= 0)] = np.nan
        return m
    msg_ = f"unsupported depth encoding {msg.encoding!r}"
    raise DecodeError(msg_)


def compressed_bytes_to_rgb(data: bytes, fmt: str) -> np.ndarray:
    """A CompressedImage's payload (jpeg or png; ``fmt`` its format, for the error) → (H, W, 3)
    uint8 RGB."""
    buf = np.frombuffer(data, dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if img is None:
        msg_ = f"cannot decode compressed image (format {fmt!r})"
        raise DecodeError(msg_)
    return img[..., ::-1].copy()


def compressed_depth_to_array(msg: Any) -> np.ndarray:
    """image_transport ``compressedDepth`` → (H, W) float32 [m], NaN invalid.

    The payload is a 12-byte header (format int32, depth quantisation a, b float32) and a PNG.
    16UC1 PNGs hold millimetres; 32FC1 ones hold quantised inverse depth, d = a / (q − b).
    """
    data = bytes(msg.data)
    fmt = str(msg.format)
    if len(data) < 12:
        msg_ = "compressedDepth payload shorter than its 12-byte header"
        raise DecodeError(msg_)
    _, qa, qb = struct.unpack("<iff", data[:12])
    img = cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint16:
        msg_ = f"cannot decode compressedDepth PNG (format {fmt!r})"
        raise DecodeError(msg_)
    if "32FC1" in fmt.upper():
        q = img.astype(np.float32)
        with np.errstate(divide="ignore"):
            out = qa / (q - qb)
        out[(img == 0) | ~np.isfinite(out) | (out <= 0)] = np.nan
        return out.astype(np.float32)
    out = img.astype(np.float32) / 1000.0
    out[img == 0] = np.nan
    return out


def camera_info_to_model(msg: Any) -> CameraModel:
    """sensor_msgs/CameraInfo (ROS 1 ``K D`` or ROS 2 ``k d``) → CameraModel."""
    K = np.asarray(_field(msg, "k", "K"), dtype=np.float64).reshape(-1)
    D = np.asarray(_field(msg, "d", "D"), dtype=np.float64).reshape(-1)
    if K.size != 9 or K[0] <= 0 or K[4] <= 0:
        msg_ = f"camera_info has no intrinsics (K = {K.tolist()})"
        raise DecodeError(msg_)
    model = str(getattr(msg, "distortion_model", "") or "plumb_bob")
    try:
        return CameraModel(
            int(msg.width),
            int(msg.height),
            K.reshape(3, 3),
            D,
            model,
            str(msg.header.frame_id).lstrip("/"),
        )
    except CalibError as err:
        raise DecodeError(str(err)) from err


def scan_to_record(msg: Any) -> Scan:
    """sensor_msgs/LaserScan → Scan."""
    try:
        return Scan(
            stamp_ns(msg.header),
            str(msg.header.frame_id).lstrip("/"),
            float(msg.angle_min),
            float(msg.angle_increment),
            np.asarray(msg.ranges, dtype=np.float32),
            float(msg.range_min),
            float(msg.range_max),
        )
    except CalibError as err:
        raise DecodeError(str(err)) from err


def _pose_to_transform(pose: Any) -> Transform:
    p, q = pose.position, pose.orientation
    return Transform.from_quat([p.x, p.y, p.z], [q.x, q.y, q.z, q.w])


def tf_to_transforms(msg: Any) -> list[tuple[str, str, int, Transform]]:
    """tf2_msgs/TFMessage → [(parent, child, stamp_ns, transform)]; bad entries dropped."""
    out = []
    for ts in msg.transforms:
        t, q = ts.transform.translation, ts.transform.rotation
        try:
            tr = Transform.from_quat([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
        except CalibError:  # a zero quaternion in one entry must not drop the others
            continue
        out.append(
            (
                str(ts.header.frame_id).lstrip("/"),
                str(ts.child_frame_id).lstrip("/"),
                stamp_ns(ts.header),
                tr,
            )
        )
    return out


def pose_stamped_to_goal(msg: Any) -> tuple[int, str, np.ndarray]:
    """geometry_msgs/PoseStamped → (stamp_ns, frame_id, xy (2,))."""
    p = msg.pose.position
    xy = np.array([float(p.x), float(p.y)])
    if not np.all(np.isfinite(xy)):
        msg_ = "goal position is not finite"
        raise DecodeError(msg_)
    return stamp_ns(msg.header), str(msg.header.frame_id).lstrip("/"), xy
