import struct
from types import SimpleNamespace as Ns

import cv2
import numpy as np
import pytest

from bags.convert import (
    camera_info_to_model,
    compressed_bytes_to_rgb,
    compressed_depth_to_array,
    depth_to_array,
    image_to_rgb,
    pose_stamped_to_goal,
    scan_to_record,
    stamp_ns,
    tf_to_transforms,
)
from bags.errors import DecodeError

HDR = Ns(stamp=Ns(sec=12, nanosec=345), frame_id="/cam")
HDR1 = Ns(stamp=Ns(secs=12, nsecs=345), frame_id="cam")  # rospy names


def _img(arr, encoding, step=None, big=0):
    h, w = arr.shape[:2]
    row = arr.reshape(h, -1).view(np.uint8) if arr.dtype != np.uint8 else arr.reshape(h, -1)
    step = step or row.shape[1]
    pad = np.zeros((h, step), np.uint8)
    pad[:, : row.shape[1]] = row
    return Ns(
        header=HDR,
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=big,
        step=step,
        data=pad.tobytes(),
    )


def test_stamps_ros1_and_ros2():
    assert stamp_ns(HDR) == stamp_ns(HDR1) == 12_000_000_345


def test_colour_encodings_with_step_padding():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    assert np.array_equal(image_to_rgb(_img(rgb, "rgb8", step=12)), rgb)
    assert np.array_equal(image_to_rgb(_img(rgb[..., ::-1].copy(), "bgr8")), rgb)
    rgba = np.concatenate([rgb, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(image_to_rgb(_img(rgba, "rgba8")), rgb)
    assert np.array_equal(image_to_rgb(_img(rgba[..., [2, 1, 0, 3]].copy(), "bgra8")), rgb)
    mono = rgb[..., 0].copy()
    assert np.array_equal(image_to_rgb(_img(mono, "mono8"))[..., 2], mono)


def test_depth_16uc1_millimetres_zero_invalid_and_big_endian():
    mm = np.array([[0, 1000], [2500, 65535]], dtype=np.uint16)
    d = depth_to_array(_img(mm, "16UC1"))
    assert np.isnan(d[0, 0]) and d[0, 1] == 1.0 and d[1, 0] == 2.5
    big = _img(mm.astype(">u2"), "16UC1", big=1)
    np.testing.assert_array_equal(depth_to_array(big), d)


def test_depth_32fc1_nan_and_zero_invalid():
    m = np.array([[np.nan, 0.0], [1.25, -1.0]], dtype=np.float32)
    d = depth_to_array(_img(m, "32FC1"))
    assert d.dtype == np.float32 and np.isnan(d[0]).all() and d[1, 0] == 1.25 and np.isnan(d[1, 1])


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (
            Ns(
                header=HDR,
                height=2,
                width=3,
                encoding="rgb8",
                step=9,
                is_bigendian=0,
                data=b"\0" * 10,
            ),
            "data has 10 bytes, expected 18",
        ),
        (
            Ns(
                header=HDR,
                height=2,
                width=3,
                encoding="yuv422",
                step=6,
                is_bigendian=0,
                data=b"\0" * 12,
            ),
            "unsupported colour encoding 'yuv422'",
        ),
        (
            Ns(
                header=HDR,
                height=2,
                width=3,
                encoding="rgb8",
                step=4,
                is_bigendian=0,
                data=b"\0" * 12,
            ),
            "step 4 too small",
        ),
    ],
)
def test_malformed_images(msg, reason):
    with pytest.raises(DecodeError, match=reason):
        image_to_rgb(msg)


def test_compressed_colour_and_depth():
    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[..., 0] = 200
    _, png = cv2.imencode(".png", rgb[..., ::-1])
    assert np.array_equal(compressed_bytes_to_rgb(png.tobytes(), "png"), rgb)
    mm = np.array([[0, 1500]], dtype=np.uint16)
    _, dpng = cv2.imencode(".png", mm)
    msg = Ns(
        format="16UC1; compressedDepth png", data=struct.pack("<iff", 0, 0, 0) + dpng.tobytes()
    )
    d = compressed_depth_to_array(msg)
    assert np.isnan(d[0, 0]) and d[0, 1] == 1.5
    # 32FC1: quantised inverse depth q = a / d + b
    a, b = 100.0, -1.0
    q = np.array([[0, int(a / 2.0 + b)]], dtype=np.uint16)
    _, qpng = cv2.imencode(".png", q)
    msg = Ns(format="32FC1; compressedDepth", data=struct.pack("<iff", 0, a, b) + qpng.tobytes())
    d = compressed_depth_to_array(msg)
    assert np.isnan(d[0, 0]) and d[0, 1] == pytest.approx(2.0)
    with pytest.raises(DecodeError, match="cannot decode compressed image"):
        compressed_bytes_to_rgb(b"garbage", "jpeg")


def test_decode_pair_keeps_a_cameras_jpeg_and_nothing_else():
    from collections import Counter

    from bags.frames import decode_pair
    from calib.camera import CameraModel
    from calib.errors import CalibError
    from calib.records import RgbdFrame

    cam = CameraModel(8, 6, np.array([[5.0, 0, 3.5], [0, 5.0, 2.5], [0, 0, 1]]), [], "none", "c")
    rgb = np.zeros((6, 8, 3), np.uint8)
    rgb[..., 1] = 180
    depth = _img(np.full((6, 8), 2.0, np.float32), "32FC1")
    jpeg = cv2.imencode(".jpg", rgb[..., ::-1])[1].tobytes()
    png = cv2.imencode(".png", rgb[..., ::-1])[1].tobytes()
    skipped: Counter[str] = Counter()
    frames = [
        decode_pair(1, Ns(header=HDR, format=fmt, data=data), depth, cam, skipped)
        for fmt, data in (("bgr8; jpeg compressed bgr8", jpeg), ("png", png))
    ]
    frames.append(decode_pair(1, _img(rgb, "rgb8"), depth, cam, skipped))
    assert not skipped
    assert frames[0].rgb_jpeg == jpeg and frames[1].rgb_jpeg is None and frames[2].rgb_jpeg is None
    assert np.array_equal(frames[1].rgb, rgb) and np.array_equal(frames[2].rgb, rgb)
    assert np.abs(frames[0].rgb.astype(int) - rgb).max() <= 3  # the JPEG, decoded
    with pytest.raises(CalibError, match="rgb_jpeg: not a JPEG"):
        RgbdFrame(1, rgb, frames[0].depth, cam, rgb_jpeg=png)


def test_camera_info_ros1_and_ros2():
    k = [500.0, 0, 320, 0, 501, 240, 0, 0, 1]
    ros2 = Ns(
        header=HDR, width=640, height=480, k=k, d=[0.1, 0, 0, 0, 0], distortion_model="plumb_bob"
    )
    ros1 = Ns(header=HDR1, width=640, height=480, K=k, D=[], distortion_model="")
    for m in (camera_info_to_model(ros2), camera_info_to_model(ros1)):
        assert m.K[1, 1] == 501 and m.frame_id == "cam"
    with pytest.raises(DecodeError, match="no intrinsics"):
        camera_info_to_model(Ns(header=HDR, width=640, height=480, k=[0.0] * 9, d=[]))


def test_scan_tf_goal():
    s = scan_to_record(
        Ns(
            header=HDR,
            angle_min=-1.0,
            angle_increment=0.5,
            ranges=[1.0, np.inf, 30.0],
            range_min=0.05,
            range_max=25.0,
        )
    )
    assert s.stamp_ns == 12_000_000_345 and s.valid.tolist() == [True, False, False]
    np.testing.assert_allclose(s.angles, [-1.0, -0.5, 0.0])
    ts = Ns(
        header=HDR,
        child_frame_id="base",
        transform=Ns(translation=Ns(x=1.0, y=2.0, z=0.0), rotation=Ns(x=0.0, y=0.0, z=0.0, w=1.0)),
    )
    bad = Ns(
        header=HDR,
        child_frame_id="x",
        transform=Ns(translation=Ns(x=0, y=0, z=0), rotation=Ns(x=0, y=0, z=0, w=0)),
    )
    out = tf_to_transforms(Ns(transforms=[ts, bad]))
    assert len(out) == 1 and out[0][:3] == ("cam", "base", 12_000_000_345)
    goal = pose_stamped_to_goal(Ns(header=HDR, pose=Ns(position=Ns(x=3.0, y=-1.0, z=0.0))))
    assert goal[1] == "cam" and goal[2].tolist() == [3.0, -1.0]
