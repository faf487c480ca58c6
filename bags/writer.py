"""The output recording: a ROS 2 bag (mcap) with the social cost map and the people.

Written under a temporary name beside the target and renamed when complete, so an interrupted
run never leaves a bag that looks finished.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from bags.errors import BagError
from bags.messages import MessageFactory
from bags.reader import typestore_for

__all__ = ["COSTMAP_TOPIC", "PEOPLE_TOPIC", "OutputBag", "publish", "staging_dir"]

COSTMAP_TOPIC = "/social_costmap"
PEOPLE_TOPIC = "/social_costmap/people"


def staging_dir(path: Path) -> Path:
    """A hidden folder beside ``path`` where it is written before it is complete.

    The recording is written as ``staging_dir(path) / path.name``, so the files inside a ROS 2
    bag folder already carry their final names.
    """
    return path.with_name(f".{path.name}.partial")


def publish(stage: Path, path: Path) -> None:
    """Move the finished ``stage / path.name`` to ``path`` (replacing it), drop ``stage``."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    (stage / path.name).rename(path)
    shutil.rmtree(stage, ignore_errors=True)


class OutputBag:
    """Context manager writing ``path`` (a ROS 2 bag folder, mcap storage).

    Args:
        path: the bag folder to create.
        force: replace an existing ``path`` (only once the new bag is complete).
        inputs: recordings being read; writing into one of them is refused.
        costmap_topic, people_topic: the topics of the cost maps and their people (the live
            node's ``costmap_topic``, ``people_topic``).

    Raises:
        BagError: ``path`` exists without ``force``, or lies inside an input.
    """

    def __init__(
        self,
        path: Path,
        *,
        force: bool = False,
        inputs: tuple[Path, ...] = (),
        costmap_topic: str = COSTMAP_TOPIC,
        people_topic: str = PEOPLE_TOPIC,
    ) -> None:
        self.path = Path(path)
        self.costmap_topic, self.people_topic = costmap_topic, people_topic
        self.force = force
        target = self.path.resolve()
        for src in inputs:
            src = Path(src).resolve()
            if target == src or src in target.parents:
                msg = f"refusing to write {self.path} into the input recording {src}"
                raise BagError(msg)
        if self.path.exists() and not force:
            msg = f"{self.path} exists; pass --force to replace it"
            raise BagError(msg)
        self.stage = staging_dir(self.path)
        self.tmp = self.stage / self.path.name
        self._writer: Any = None
        self._conns: dict[str, Any] = {}
        self._factory = MessageFactory(typestore_for(ros1=False), ros1=False)
        self.counts = {costmap_topic: 0, people_topic: 0}

    def __enter__(self) -> OutputBag:
        from rosbags.rosbag2 import StoragePlugin, Writer

        shutil.rmtree(self.stage, ignore_errors=True)
        self.stage.mkdir(parents=True)
        self._writer = Writer(self.tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        return self

    def _write(self, topic: str, ns: int, msg: Any) -> None:
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_connection(
                topic, msg.__msgtype__, typestore=self._factory.store
            )
        self._writer.write(self._conns[topic], ns, self._factory.serialize(msg))
        self.counts[topic] += 1

    def write_costmap(
        self, ns: int, frame_id: str, origin_xy: np.ndarray, resolution: float, values: np.ndarray
    ) -> None:
        """One nav_msgs/OccupancyGrid: ``values`` int8 (n × n) row-major, 0..100."""
        n = math.isqrt(values.size)
        msg = self._factory.occupancy_grid(ns, frame_id, origin_xy, resolution, values, n)
        self._write(self.costmap_topic, ns, msg)

    def write_people(self, ns: int, frame_id: str, xy: np.ndarray) -> None:
        """One geometry_msgs/PoseArray of people positions (n, 2) [m] on the floor."""
        self._write(self.people_topic, ns, self._factory.pose_array(ns, frame_id, xy))

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self._writer.close()
        if exc_type is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            return
        publish(self.stage, self.path)
