"""The ROS 1 adapter of ``socialnav.live.node`` (rospy): subscriptions, latched publishers, logging.

rospy comes from the ROS install, or else from Debian's ROS 1 packages (appended after this
environment's own packages, so that they never shadow them: Debian's numpy is older).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bags.messages import MessageFactory
from socialnav.live.protocol import LiveError, message_type

__all__ = ["Ros1"]

_DEBIAN_DIST = Path("/usr/lib/python3/dist-packages")
_CHECK_S = 1.0  # how often the master is asked whether it is still the same one


def _import_rospy() -> Any:
    try:
        import rospy
    except ImportError:
        if _DEBIAN_DIST.is_dir() and str(_DEBIAN_DIST) not in sys.path:
            sys.path.append(str(_DEBIAN_DIST))
        try:
            import rospy
        except ImportError as err:
            msg = (
                f"ROS 1 is not available ({err}): source your ROS setup, or on Debian install "
                "python3-rospy python3-sensor-msgs python3-nav-msgs python3-geometry-msgs "
                "python3-tf2-msgs"
            )
            raise LiveError(msg) from err
    return rospy


def message_class(factory: MessageFactory, role: str, topic: str) -> type:
    """The class a role's topic carries (CompressedImage for ``…/compressed[Depth]``)."""
    name = message_type(role, topic)
    try:
        return factory._t[name]
    except (ImportError, AttributeError) as err:
        pkg = name.split("/")[0].replace("_", "-")
        msg = f"ROS message package {name.split('/')[0]} missing ({err}); on Debian: python3-{pkg}"
        raise LiveError(msg) from err


class Ros1:
    """A rospy node (``socialnav.live.node.Middleware``).

    Args:
        name: the node's name.
        argv: ROS 1 arguments (``__name:=``, ``__log:=``, remaps, as roslaunch passes them).
    """

    ros1 = True

    def __init__(self, name: str, argv: list[str]) -> None:
        rospy = self.rospy = _import_rospy()
        self.factory = MessageFactory.for_client(ros1=True, time=rospy.Time)
        for cls in ("nav_msgs/msg/OccupancyGrid", "geometry_msgs/msg/PoseArray"):
            try:
                self.factory._t[cls]
            except (ImportError, AttributeError) as err:
                msg = f"ROS 1 message packages missing ({err}); on Debian: python3-nav-msgs"
                raise LiveError(msg) from err
        try:
            rospy.init_node(name, argv=[sys.argv[0], *argv], disable_signals=True)
            self.master_pid = rospy.get_master().getPid()[2]
        except Exception as err:  # rospy raises socket errors and ROSInitException alike
            msg = f"cannot reach the ROS master ({err}): is roscore running, ROS_MASTER_URI set?"
            raise LiveError(msg) from err
        self._subs: list[Any] = []
        self._last_check = time.monotonic()

    def subscribe(self, role: str, topic: str, callback: Callable[[Any], None]) -> None:
        image = role in ("rgb", "depth")
        self._subs.append(
            self.rospy.Subscriber(
                topic,
                message_class(self.factory, role, topic),
                callback,
                queue_size=2 if image else 100,
                buff_size=2**24 if image else 65536,
                tcp_nodelay=True,
            )
        )

    def publisher(self, topic: str, kind: str) -> Callable[[Any], None]:
        # latched: a costmap layer that subscribes late still gets the newest map
        pub = self.rospy.Publisher(topic, self.factory._t[kind], queue_size=2, latch=True)
        return pub.publish

    def ok(self) -> bool:
        return not self.rospy.is_shutdown()

    def check(self) -> None:
        """A master that went away, or was restarted (our registrations are lost with it)."""
        now = time.monotonic()
        if now - self._last_check < _CHECK_S:
            return
        self._last_check = now
        try:
            pid = self.rospy.get_master().getPid()[2]
        except Exception as err:  # socket errors: no master
            msg = f"the ROS master went away ({err}); start the node again with the master"
            raise LiveError(msg) from err
        if pid != self.master_pid:
            msg = (
                "the ROS master was restarted (its registrations are lost); start the node "
                "again, or let roslaunch respawn it"
            )
            raise LiveError(msg)

    def info(self, text: str) -> None:
        self.rospy.loginfo(text)

    def warn(self, text: str) -> None:
        self.rospy.logwarn(text)

    def close(self) -> None:
        for s in self._subs:
            s.unregister()
        self.rospy.signal_shutdown("socialnav live finished")
