"""The simulated world as the robot's sensors see it, rendered: RGB-D frames with real person
crops (the sample recording's renderer, ``sampleworld.world.SampleWorld``), its laser, and the
TIAGo TF tree with the head turned, at the simulation's state."""

from __future__ import annotations

import math

import numpy as np

from calib.transform import Transform, rpy_to_matrix
from sampleworld.world import Actor, SampleWorld, Sprite
from sim.world import World

__all__ = ["SimView"]


class SimView(SampleWorld):
    """``SampleWorld``'s cameras, laser and TF on a ``sim.world.World``: call ``show`` with the
    world and the robot's pose before rendering a stamp.

    The room is the world's bounding box (its walls are boxes), without the sample's counter;
    person k of the world wears sprite ``id % len(sprites)`` and a height drawn from its id.
    """

    def __init__(self, sprites: list[Sprite], world: World, seed: int = 0) -> None:
        lo = world.walls.reshape(-1, 2).min(axis=0)
        hi = world.walls.reshape(-1, 2).max(axis=0)
        self._xy = np.zeros((0, 2))
        self._pose = (0.0, 0.0, 0.0)
        self._pan = 0.0
        super().__init__(
            sprites,
            seed=seed,
            room=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
            counter=None,
        )

    def _script(self) -> list[Actor]:
        return []

    def _drive(self) -> None:
        pass

    def show(self, world: World, pose: tuple[float, float, float], pan: float) -> None:
        """The state to render: the world's people, the robot at ``pose``, the head's pan."""
        self._xy = world.positions()
        self.people = [
            Actor(
                path=lambda t: np.zeros(2),  # never asked: positions come from the world
                height=1.62 + 0.23 * ((p.id * 0.618034) % 1.0),
                sprite=p.id,
                role=p.role,
            )
            for p in world.people
        ]
        self._pose, self._pan = pose, pan

    def people_xy(self, ns: int) -> np.ndarray:
        return self._xy.copy()

    def robot_pose(self, ns: int) -> tuple[np.ndarray, float]:
        return np.array(self._pose[:2]), self._pose[2]

    def dynamic_transforms(self, ns: int) -> list[tuple[str, str, Transform]]:
        out = super().dynamic_transforms(ns)
        pan = Transform(rpy_to_matrix(0.0, 0.0, self._pan), np.array([0.182, 0.0, 0.0]))
        return [(p, c, pan if c == "head_1_link" else tr) for p, c, tr in out]

    @property
    def yaw_of_camera(self) -> float:
        """The optical axis' heading in the world [rad] (for tests)."""
        r = self.camera_pose(0).rotation
        return math.atan2(r[1, 2], r[0, 2])
