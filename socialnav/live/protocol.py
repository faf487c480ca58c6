"""What the live node's core and its middleware adapters share: the ``Middleware`` protocol an
adapter implements, the message type of each topic role, the lifecycle modes and ``LiveError``.
The adapters (``socialnav.live.ros1``, ``socialnav.live.ros2``) import this module and nothing
else of the node (docs/architecture.md, "The live node")."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from socialnav.errors import SocialnavError

__all__ = ["LIFECYCLE", "ROLE_TYPES", "LiveError", "Middleware", "message_type"]

#: The ROS 2 node's lifecycle modes: a plain node; a managed one that waits for its
#: transitions; a managed one that configures and activates itself (``run_live``).
LIFECYCLE = ("off", "managed", "autostart")

#: The message type each role's topic carries (images: or CompressedImage, see message_type);
#: its keys are the roles of ``bags.frames.ROLES``, the one table of them (a test checks).
ROLE_TYPES = {
    "rgb": "sensor_msgs/msg/Image",
    "depth": "sensor_msgs/msg/Image",
    "camera_info": "sensor_msgs/msg/CameraInfo",
    "scan": "sensor_msgs/msg/LaserScan",
    "tf": "tf2_msgs/msg/TFMessage",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "goal": "geometry_msgs/msg/PoseStamped",
}


def message_type(role: str, topic: str) -> str:
    """The type of a role's topic: CompressedImage for ``…/compressed[Depth]`` images."""
    if role in ("rgb", "depth") and topic.endswith(("/compressed", "/compressedDepth")):
        return "sensor_msgs/msg/CompressedImage"
    return ROLE_TYPES[role]


class LiveError(SocialnavError):
    """The node cannot start or cannot go on (printed as one line by the CLI)."""


class Middleware(Protocol):
    """What the core needs of a ROS client library (``socialnav.live.ros1``: rospy,
    ``socialnav.live.ros2``: rclpy)."""

    ros1: bool
    factory: Any  # bags.messages.MessageFactory of the library's classes

    def subscribe(self, role: str, topic: str, callback: Callable[[Any], None]) -> None: ...

    def publisher(self, topic: str, kind: str) -> Callable[[Any], None]: ...

    def ok(self) -> bool: ...

    def info(self, text: str) -> None: ...

    def warn(self, text: str) -> None: ...

    def check(self) -> None:
        """Raise LiveError when the middleware is gone for good (ROS 1: the master)."""

    def close(self) -> None: ...
