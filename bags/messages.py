"""Building ROS messages from records: one duck-typed factory for rosbags (writing recordings),
rospy and rclpy (publishing live).

The factory looks message classes up by name (``sensor_msgs/msg/Image``): in a rosbags
typestore, or in the Python message packages of the ROS client library that is installed
(``sensor_msgs.msg.Image``). The client libraries differ only in their time class and in what
their array fields take (numpy for rosbags, ``array.array`` for rclpy, bytes or lists for rospy).
"""

from __future__ import annotations

import array
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

from calib.camera import CameraModel
from calib.records import Scan
from calib.transform import Transform

__all__ = ["MessageFactory"]


class _Classes:
    """Message classes by rosbags-style name from the installed Python message packages."""

    def __getitem__(self, name: str) -> type:
        pkg, _, cls = name.split("/")
        return getattr(importlib.import_module(f"{pkg}.msg"), cls)


class MessageFactory:
    """Messages of one kind; ``ros1`` selects ROS 1 field names (``K``, ``seq``).

    Args:
        typestore: a rosbags typestore (see ``bags.reader.typestore_for``), or None for the
            installed message packages (rospy, rclpy: see ``for_client``).
        ros1: whether the messages are ROS 1 ones.
        arrays: what array fields take: ``numpy`` (rosbags), ``array`` (rclpy: array.array),
            ``python`` (rospy: bytes for uint8, else lists).
        time: builds a stamp from (seconds, nanoseconds) (rospy.Time); default
            builtin_interfaces/Time.
    """

    def __init__(
        self,
        typestore: Any,
        ros1: bool,
        *,
        arrays: str = "numpy",
        time: Callable[[int, int], Any] | None = None,
    ) -> None:
        self.store = typestore
        self.ros1 = ros1
        self.arrays = arrays
        self._t = typestore.types if typestore is not None else _Classes()
        self._time = time

    @classmethod
    def for_client(cls, ros1: bool, time: Callable[[int, int], Any] | None = None) -> Any:
        """A factory of the installed client library's classes: rospy (``ros1``, with
        ``time=rospy.Time``) or rclpy."""
        return cls(None, ros1, arrays="python" if ros1 else "array", time=time)

    def serialize(self, msg: Any) -> bytes:
        """Bytes for a bag of this flavour (ROS 1 or CDR); rosbags messages only."""
        if self.ros1:
            return bytes(self.store.serialize_ros1(msg, msg.__msgtype__))
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__))

    def _array(self, a: np.ndarray) -> Any:
        a = np.ascontiguousarray(a)
        if self.arrays == "numpy":
            return a
        if self.arrays == "array":
            return array.array(a.dtype.char if a.dtype != np.int8 else "b", a.tobytes())
        return a.tobytes() if a.dtype == np.uint8 else a.tolist()

    def time(self, ns: int) -> Any:
        sec, nsec = int(ns // 1_000_000_000), int(ns % 1_000_000_000)
        if self._time is not None:
            return self._time(sec, nsec)
        return self._t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)

    def header(self, ns: int, frame_id: str) -> Any:
        h = self._t["std_msgs/msg/Header"]
        if self.ros1:
            return h(seq=0, stamp=self.time(ns), frame_id=frame_id)
        return h(stamp=self.time(ns), frame_id=frame_id)

    def image(self, ns: int, frame_id: str, array: np.ndarray, encoding: str) -> Any:
        """sensor_msgs/Image from (H, W[, C]) pixels in ``encoding`` (little endian)."""
        a = np.ascontiguousarray(array)
        h, w = a.shape[:2]
        data = a.reshape(h, -1).view(np.uint8).reshape(-1)
        return self._t["sensor_msgs/msg/Image"](
            header=self.header(ns, frame_id),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=data.size // h,
            data=self._array(data),
        )

    def camera_info(self, ns: int, cam: CameraModel) -> Any:
        P = np.zeros((3, 4))
        P[:, :3] = cam.K
        mats = {
            "D": self._array(np.asarray(cam.D, np.float64)),
            "K": cam.K.ravel().copy(),
            "R": np.eye(3).ravel(),
            "P": P.ravel(),
        }
        if not self.ros1:
            mats = {k.lower(): v for k, v in mats.items()}
        roi = self._t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self._t["sensor_msgs/msg/CameraInfo"](
            header=self.header(ns, cam.frame_id),
            height=cam.height,
            width=cam.width,
            distortion_model=cam.distortion_model
            if cam.distortion_model != "none"
            else "plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **mats,
        )

    def scan(self, s: Scan) -> Any:
        n = len(s.ranges)
        return self._t["sensor_msgs/msg/LaserScan"](
            header=self.header(s.stamp_ns, s.frame_id),
            angle_min=s.angle_min,
            angle_max=s.angle_min + s.angle_increment * max(n - 1, 0),
            angle_increment=s.angle_increment,
            time_increment=0.0,
            scan_time=0.0,
            range_min=s.range_min,
            range_max=s.range_max,
            ranges=self._array(np.asarray(s.ranges, np.float32)),
            intensities=self._array(np.zeros(0, np.float32)),
        )

    def _vec3(self, v: np.ndarray) -> Any:
        return self._t["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _quat(self, q: np.ndarray) -> Any:
        return self._t["geometry_msgs/msg/Quaternion"](
            x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
        )

    def pose(self, tr: Transform) -> Any:
        return self._position(tr.translation, self._quat(tr.quat))

    def _position(self, p: np.ndarray, orientation: Any) -> Any:
        return self._t["geometry_msgs/msg/Pose"](
            position=self._t["geometry_msgs/msg/Point"](
                x=float(p[0]), y=float(p[1]), z=float(p[2])
            ),
            orientation=orientation,
        )

    def tf(self, items: list[tuple[str, str, int, Transform]]) -> Any:
        """tf2_msgs/TFMessage from (parent, child, stamp_ns, transform)."""
        stamped = [
            self._t["geometry_msgs/msg/TransformStamped"](
                header=self.header(ns, parent),
                child_frame_id=child,
                transform=self._t["geometry_msgs/msg/Transform"](
                    translation=self._vec3(tr.translation), rotation=self._quat(tr.quat)
                ),
            )
            for parent, child, ns, tr in items
        ]
        return self._t["tf2_msgs/msg/TFMessage"](transforms=stamped)

    def odometry(
        self,
        ns: int,
        frame_id: str,
        child: str,
        pose: Transform,
        linear: np.ndarray,
        angular: np.ndarray,
    ) -> Any:
        """nav_msgs/Odometry: pose in ``frame_id``, twist in ``child``; covariances zero."""
        t = self._t
        twist = t["geometry_msgs/msg/Twist"](linear=self._vec3(linear), angular=self._vec3(angular))
        return t["nav_msgs/msg/Odometry"](
            header=self.header(ns, frame_id),
            child_frame_id=child,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self.pose(pose), covariance=np.zeros(36)
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
        )

    def pose_stamped(self, ns: int, frame_id: str, tr: Transform) -> Any:
        return self._t["geometry_msgs/msg/PoseStamped"](
            header=self.header(ns, frame_id), pose=self.pose(tr)
        )

    def pose_array(self, ns: int, frame_id: str, xy: np.ndarray) -> Any:
        """geometry_msgs/PoseArray from (n, 2) positions (z = 0) or (n, 3)."""
        pts = np.asarray(xy, dtype=np.float64)
        pts = pts.reshape(len(pts), -1) if pts.size else np.zeros((0, 3))
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        # unrotated: the identity quaternion, without a transform per person (a transform's
        # checks were most of writing the people: 0.5 ms a person on a Zen 1 EPYC)
        unrotated = self._quat(np.array([0.0, 0.0, 0.0, 1.0]))
        poses = [self._position(p, unrotated) for p in pts]
        return self._t["geometry_msgs/msg/PoseArray"](header=self.header(ns, frame_id), poses=poses)

    def occupancy_grid(
        self,
        ns: int,
        frame_id: str,
        origin_xy: np.ndarray,
        resolution: float,
        values: np.ndarray,
        size: int,
    ) -> Any:
        """nav_msgs/OccupancyGrid; ``values`` int8 row-major (size × size)."""
        origin = Transform(np.eye(3), np.array([origin_xy[0], origin_xy[1], 0.0]))
        info = self._t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(ns),
            resolution=float(resolution),
            width=size,
            height=size,
            origin=self.pose(origin),
        )
        return self._t["nav_msgs/msg/OccupancyGrid"](
            header=self.header(ns, frame_id),
            info=info,
            data=self._array(np.asarray(values, np.int8)),
        )
