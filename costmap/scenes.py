"""Social scenes (people, goal, which people queue or talk) and their labels: the cost a planner
should see. Generators: ``costmap.generators``; their parameters and the tables tied to the stored
test sets and the training mixtures: ``costmap.scene_params``.

All positions are in the grid frame: metres, robot at the origin, world-aligned axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from costmap.errors import SceneError
from costmap.geometry import (
    convex_region,
    polyline_nearest,
    region_distance,
)
from costmap.grid import GRID, GridSpec

__all__ = ["LabelConfig", "Scene", "label", "queue_polyline", "tail_direction"]


@dataclass(frozen=True)
class Scene:
    """People and goal of one scene, with the ground truth of who queues and who talks.

    Attributes:
        people: (n, 2) positions [m].
        goal: (2,) [m] or None.
        queue: indices into ``people`` of the queued people, from the goal to the tail.
        groups: index tuples of the members of each group talking.
    """

    people: np.ndarray
    goal: np.ndarray | None
    queue: tuple[int, ...] = ()
    groups: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        people = np.asarray(self.people, dtype=np.float64).reshape(-1, 2)
        object.__setattr__(self, "people", people)
        if self.goal is not None:
            goal = np.asarray(self.goal, dtype=np.float64)
            if goal.shape != (2,):
                msg = f"goal: expected shape (2,), got {goal.shape}"
                raise SceneError(msg)
            object.__setattr__(self, "goal", goal)
        if self.queue and self.goal is None:
            msg = "a queue needs a goal"
            raise SceneError(msg)
        for idx in (self.queue, *self.groups):
            if any(i < 0 or i >= len(people) for i in idx):
                msg = f"person index out of range 0..{len(people) - 1}: {idx}"
                raise SceneError(msg)

    @classmethod
    def empty(cls) -> Scene:
        """A scene with nobody and no goal."""
        return cls(np.zeros((0, 2)), None)


@dataclass(frozen=True)
class LabelConfig:
    """Shape of the social obstacles, derived from the robot's radius.

    Attributes:
        robot_radius: radius of the robot's footprint [m]. The queue corridor must let the robot
            through (half width = radius + clearance); its walls must be thick enough that a
            planner cannot slip through a cell-sized gap (thickness = radius + 0.1 m, at least
            two cells); groups are grown by the radius so the footprint stays out of them.
        clearance: free space beside the robot inside the queue corridor [m].
    """

    robot_radius: float = 0.3
    clearance: float = 0.15

    @property
    def corridor_half_width(self) -> float:
        """Half width of the free corridor along the queue [m]."""
        return self.robot_radius + self.clearance

    @property
    def wall_thickness(self) -> float:
        """Thickness of the U's walls [m]."""
        return max(self.robot_radius + 0.1, 0.4)

    @property
    def tail_extension(self) -> float:
        """How far the walls run past the last person, forming the entrance [m]."""
        return 2.0 * self.robot_radius + 0.2

    @property
    def group_margin(self) -> float:
        """Growth of a group's hull in its label [m]."""
        return self.robot_radius

    @property
    def in_line_band(self) -> float:
        """Distance from the queue line that counts as being in line (mid-wall) [m]."""
        return self.corridor_half_width + self.wall_thickness / 2.0


def tail_direction(vertices: np.ndarray) -> np.ndarray:
    """Unit direction of the queue at its tail, from a vertex two steps back to the last."""
    back = vertices[max(len(vertices) - 3, 0)]
    d = vertices[-1] - back
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([1.0, 0.0])


def queue_polyline(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The queue line (goal, first … last person) and its unit direction at the tail."""
    if not scene.queue or scene.goal is None:
        msg = "scene has no queue"
        raise SceneError(msg)
    verts = np.vstack([scene.goal[None], scene.people[list(scene.queue)]])
    return verts, tail_direction(verts)


def label(scene: Scene, spec: GridSpec = GRID, cfg: LabelConfig = LabelConfig()) -> np.ndarray:
    """Ground-truth social cost (size, size) float32 in {0, 1}.

    Queue: a U of walls around the line goal → first → … → last person, closed around the goal,
    open behind the last person. Groups: the members' convex hull (for two people the segment
    between them), grown by ``cfg.group_margin``. Passers-by and the goal alone get nothing.
    """
    lab = np.zeros((spec.size, spec.size), dtype=bool)
    if scene.queue and scene.goal is not None:
        verts, u = queue_polyline(scene)
        tail = verts[-1] + u * cfg.tail_extension
        line = np.vstack([verts, tail[None]])
        hw = cfg.corridor_half_width
        rows, cols, pts = _window(line, hw + cfg.wall_thickness, spec)
        d, _ = polyline_nearest(pts, line)
        wall = (d >= hw) & (d < hw + cfg.wall_thickness) & ((pts - tail) @ u <= 0.0)
        lab[rows[wall], cols[wall]] = True
    for members in scene.groups:
        hull = convex_region(scene.people[list(members)])
        rows, cols, pts = _window(hull, cfg.group_margin, spec)
        inside = region_distance(pts, hull) <= cfg.group_margin
        lab[rows[inside], cols[inside]] = True
    return lab.astype(np.float32)


def _window(shape: np.ndarray, margin: float, spec: GridSpec) -> tuple[np.ndarray, ...]:
    """Rows, cols and centres (n, 2) of the cells in the bounding box of ``shape`` ± margin."""
    corners = np.vstack([shape.min(0) - margin, shape.max(0) + margin])
    r, c = (np.clip(k, 0, spec.size - 1) for k in spec.world_to_cell(corners))
    rr, cc = np.mgrid[r[0] : r[1] + 1, c[0] : c[1] + 1]
    rows, cols = rr.ravel(), cc.ravel()
    return rows, cols, spec.cell_to_world(rows, cols)
