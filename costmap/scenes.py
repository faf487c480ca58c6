"""Social scenes (people, goal, which people queue or talk), their generators and labels.

All positions are in the grid frame: metres, robot at the origin, world-aligned axes. Generators
are deterministic functions of a ``np.random.Generator``; every orientation is drawn freely.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from costmap.errors import SceneError
from costmap.geometry import (
    convex_region,
    densify,
    path_enters_region,
    polyline_nearest,
    region_distance,
)
from costmap.grid import GRID, GridSpec

__all__ = [
    "DEFAULT_MIXTURE",
    "MIXTURES",
    "SET_GROUPS",
    "TEST_SETS",
    "GroupParams",
    "LabelConfig",
    "QueueParams",
    "Scene",
    "SceneParams",
    "generate_test_set",
    "label",
    "queue_polyline",
    "sample_scene",
    "training_scene",
]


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


def _tail_direction(vertices: np.ndarray) -> np.ndarray:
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
    return verts, _tail_direction(verts)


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


# --------------------------------------------------------------------------- generators


@dataclass(frozen=True)
class QueueParams:
    """A queue behind the goal.

    Attributes:
        n_people: inclusive range of queued people.
        spacing: range of the distance between neighbours, and from the goal to the first [m].
        lateral: maximal deviation of each person from the queue's axis, to each side [m].
        bend: range of the sideways drift of a curved queue's axis, 10 m along it [m]; the axis
            is then a circular arc (smooth, one way, to either side), ``(0, 0)`` is straight.
        bend_at_tail: the earlier curved queues (the shipped weights' training): a sideways
            drift of at most ``bend[1]`` at the tail whatever the queue's length, growing with
            the square of the distance along the axis.
    """

    n_people: tuple[int, int] = (2, 15)
    spacing: tuple[float, float] = (0.5, 1.5)
    lateral: float = 0.5
    bend: tuple[float, float] = (0.0, 0.0)
    bend_at_tail: bool = False


@dataclass(frozen=True)
class GroupParams:
    """Groups talking in F-formations around a shared centre.

    Attributes:
        n_groups: inclusive range of groups per scene.
        n_people: inclusive range of members per group.
        neighbour_gap: range of the distance between neighbouring members [m].
    """

    n_groups: tuple[int, int] = (1, 5)
    n_people: tuple[int, int] = (2, 7)
    neighbour_gap: tuple[float, float] = (0.7, 1.5)


@dataclass(frozen=True)
class SceneParams:
    """What a scene holds and where things may stand.

    Attributes:
        queue: the queue, or None.
        groups: the groups, or None.
        goal: whether the scene has a goal (a queue always has one).
        goal_crosses_group: put the goal so that the straight line from the robot crosses the
            middle half of a group.
        baseline_crosses_group: also demand that the planner with no social map crosses that
            group (8-connected shortest paths need not follow the straight line).
        passers_by: inclusive range of isolated people (never labelled).
        min_goal_distance: least distance of the goal from the robot [m].
        goal_group_clearance: least distance from the goal to any group's hull [m].
        group_near_goal: when set, the first group's hull is at most this far from the goal [m]
            (beside the head of a queue, where the U is closed); the other clearances still hold.
        group_near_tail: when set (with a queue), the first group's hull is at most this far
            from the last queued person [m]; with ``group_near_goal`` too, head or tail by chance.
        goal_near_group: with groups and no queue, the goal is put this far (range, [m]) from
            the hull of one of the groups, on any side (a group beside the goal).
        passer_gap: least distance of a passer-by from anyone else, the goal and the queue's line
            and approach [m]: farther than a queue's largest gap, so it never reads as queued.
        passer_path_gap: least distance of a passer-by from the straight line robot → goal [m].
        edge_margin: least distance of people and goal from the grid's edge [m].
        robot_clearance: least distance from the robot to any queue or group label [m].
        label: label shapes (used to keep scenes from overlapping).
    """

    queue: QueueParams | None = None
    groups: GroupParams | None = None
    goal: bool = True
    goal_crosses_group: bool = False
    baseline_crosses_group: bool = False
    passers_by: tuple[int, int] = (0, 0)
    min_goal_distance: float = 3.0
    goal_group_clearance: float = 1.3
    group_near_goal: float | None = None
    group_near_tail: float | None = None
    goal_near_group: tuple[float, float] | None = None
    passer_gap: float = 3.5
    passer_path_gap: float = 0.0
    edge_margin: float = 1.0
    robot_clearance: float = 0.6
    label: LabelConfig = field(default_factory=LabelConfig)


TEST_SETS: dict[str, tuple[SceneParams, int, int]] = {
    # name: (parameters, number of scenes, seed) — the paper's Table 1, then past its limits
    "queue": (SceneParams(queue=QueueParams(n_people=(2, 15))), 400, 1001),
    "groups": (
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            baseline_crosses_group=True,
        ),
        300,
        1002,
    ),
    "mixed": (
        SceneParams(
            queue=QueueParams(n_people=(2, 9)), groups=GroupParams(n_groups=(1, 3), n_people=(2, 4))
        ),
        300,
        1003,
    ),
    # sparse queues: people keep 1.5–3 m apart (the paper's queues fail at ≈ 3 m)
    "spacing-1.5-2.0": (
        SceneParams(queue=QueueParams(n_people=(2, 8), spacing=(1.5, 2.0))),
        200,
        1011,
    ),
    "spacing-2.0-2.5": (
        SceneParams(queue=QueueParams(n_people=(2, 7), spacing=(2.0, 2.5))),
        200,
        1012,
    ),
    "spacing-2.5-3.0": (
        SceneParams(queue=QueueParams(n_people=(2, 6), spacing=(2.5, 3.0))),
        200,
        1013,
    ),
    # queues along a curved counter or wall: the line drifts 0.5–2.5 m sideways over 10 m
    "curved": (
        SceneParams(queue=QueueParams(n_people=(3, 12), lateral=0.3, bend=(0.5, 2.5))),
        200,
        1014,
    ),
    # the goal 0.45–1 m from a group (the paper: "groups near the goal mistaken for a queue")
    "goal-groups": (
        SceneParams(
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 5)), goal_near_group=(0.45, 1.0)
        ),
        200,
        1015,
    ),
    # a group within 2.5 m of the queue's head or of its last person
    "queue-groups": (
        SceneParams(
            queue=QueueParams(n_people=(2, 9)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 4)),
            group_near_goal=2.5,
            group_near_tail=2.5,
            goal_group_clearance=1.0,
        ),
        200,
        1016,
    ),
    # a goal alone, with 0–5 people passing by (at least 0.8 m off the straight line to it)
    "passers-by": (SceneParams(passers_by=(0, 5), passer_path_gap=0.8), 400, 1017),
}

#: Named selections of test sets (``socialnav eval --set``).
SET_GROUPS: dict[str, tuple[str, ...]] = {
    "paper": ("queue", "groups", "mixed"),
    "sparse": ("spacing-1.5-2.0", "spacing-2.0-2.5", "spacing-2.5-3.0"),
    "all-limits": (
        "spacing-1.5-2.0",
        "spacing-2.0-2.5",
        "spacing-2.5-3.0",
        "curved",
        "goal-groups",
        "queue-groups",
        "passers-by",
    ),
}
SET_GROUPS["all"] = SET_GROUPS["paper"] + SET_GROUPS["all-limits"]

_MAX_TRIES = 200


class _Placement:
    """Scene under construction: people, goal, and the shapes new things must keep clear of."""

    def __init__(self, params: SceneParams, spec: GridSpec) -> None:
        self.p = params
        self.limit = spec.extent / 2.0 - params.edge_margin
        self.people: list[np.ndarray] = []
        self.goal: np.ndarray | None = None
        self.queue: tuple[int, ...] = ()
        self.queue_keepout: np.ndarray | None = None  # polyline incl. the approach behind it
        self.hulls: list[np.ndarray] = []
        self.groups: list[tuple[int, ...]] = []

    def inside(self, pts: np.ndarray) -> bool:
        return bool(np.all(np.abs(pts) <= self.limit))

    def people_of(self, idx: tuple[int, ...]) -> np.ndarray:
        return np.asarray([self.people[i] for i in idx]).reshape(-1, 2)

    def add(self, pts: np.ndarray) -> tuple[int, ...]:
        start = len(self.people)
        self.people.extend(np.asarray(pts).reshape(-1, 2))
        return tuple(range(start, len(self.people)))


def _queue_shape(rng: np.random.Generator, qp: QueueParams) -> np.ndarray:
    """Queued people relative to the goal, axis along +x: (n, 2).

    A curved axis is the circular arc tangent to +x at the goal that drifts ``b`` sideways 10 m
    along x (radius (100 + b²) / 2b); people stand at their arc length along it, each moved
    ``lateral`` at most along the arc's normal.
    """
    n = int(rng.integers(qp.n_people[0], qp.n_people[1] + 1))
    s = np.cumsum(rng.uniform(*qp.spacing, size=n))
    lat = rng.uniform(-qp.lateral, qp.lateral, size=n)
    if qp.bend[1] <= 0:
        return np.stack([s, lat], axis=1)
    if qp.bend_at_tail:
        lat = lat + rng.uniform(-qp.bend[1], qp.bend[1]) * (s / s[-1]) ** 2
        return np.stack([s, lat], axis=1)
    b = rng.uniform(*qp.bend) * rng.choice([-1.0, 1.0])
    if abs(b) < 1e-6:
        return np.stack([s, lat], axis=1)
    radius = (100.0 + b * b) / (2.0 * abs(b))
    phi = s / radius
    side = np.sign(b)
    axis = np.stack([radius * np.sin(phi), side * radius * (1.0 - np.cos(phi))], axis=1)
    normal = np.stack([-np.sin(phi), side * np.cos(phi)], axis=1)
    return axis + (side * lat)[:, None] * normal


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _place_queue(rng: np.random.Generator, pl: _Placement) -> bool:
    qp = pl.p.queue
    cfg = pl.p.label
    assert qp is not None
    rel = _queue_shape(rng, qp)
    approach = cfg.tail_extension + 1.5
    for _ in range(_MAX_TRIES):
        R = _rot(rng.uniform(0, 2 * np.pi))
        people = rel @ R.T
        verts = np.vstack([[0.0, 0.0], people])
        u = _tail_direction(verts)
        keep = np.vstack([verts, verts[-1] + u * approach])
        lo = -pl.limit - keep.min(axis=0)
        hi = pl.limit - keep.max(axis=0)
        if np.any(lo > hi):
            continue
        goal = rng.uniform(lo, hi)
        if np.linalg.norm(goal) < pl.p.min_goal_distance:
            continue
        keep = keep + goal
        d, _ = polyline_nearest(np.zeros((1, 2)), keep)
        if d[0] < cfg.corridor_half_width + cfg.wall_thickness + pl.p.robot_clearance:
            continue
        pl.goal = goal
        pl.queue = pl.add(people + goal)
        pl.queue_keepout = keep
        return True
    return False


def _group_shape(rng: np.random.Generator, n: int, gp: GroupParams) -> np.ndarray:
    """Members around a centre at the origin: (n, 2)."""
    gap = rng.uniform(*gp.neighbour_gap)
    radius = gap / (2.0 * np.sin(np.pi / n))
    step = 2 * np.pi / n
    ang = rng.uniform(0, 2 * np.pi) + step * np.arange(n) + rng.uniform(-0.2, 0.2, n) * step
    r = radius * rng.uniform(0.9, 1.1, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def _hull_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two convex regions given by their vertices (0 if they overlap)."""
    return float(min(region_distance(a, b).min(), region_distance(b, a).min()))


def _queue_gap(cfg: LabelConfig) -> float:
    """Least distance from a group member to the queue line: the U's wall, the group's margin
    and room for the robot between them [m]."""
    return cfg.corridor_half_width + cfg.wall_thickness + cfg.group_margin + 2 * cfg.robot_radius


def _place_group(rng: np.random.Generator, pl: _Placement, n: int) -> bool:
    gp = pl.p.groups
    cfg = pl.p.label
    assert gp is not None
    shape = _group_shape(rng, n, gp)
    m = cfg.group_margin
    anchor, near = _group_anchor(rng, pl)
    for _ in range(_MAX_TRIES):
        if near is None:
            pts = shape + rng.uniform(-pl.limit, pl.limit, size=2)
        else:
            # centre at a random bearing from the anchor, the hull's near side within ``near``
            # (and no nearer than the queue's keep-out, of which the anchor is a vertex)
            reach = float(np.linalg.norm(shape, axis=1).max())
            a = rng.uniform(0, 2 * np.pi)
            off = rng.uniform(min(_queue_gap(cfg), near), near)
            pts = shape + anchor + (reach + off) * np.array([np.cos(a), np.sin(a)])
        if not pl.inside(pts):
            continue
        hull = convex_region(pts)
        if (
            anchor is not None
            and near is not None
            and region_distance(anchor[None], hull)[0] > near
        ):
            continue
        if pl.goal is not None and _reads_as_queue(pl.goal, pts):
            continue
        if region_distance(np.zeros((1, 2)), hull)[0] < m + pl.p.robot_clearance:
            continue
        if pl.goal is not None and (
            region_distance(pl.goal[None], hull)[0] < pl.p.goal_group_clearance
        ):
            continue
        if pl.queue_keepout is not None:
            d, _ = polyline_nearest(pts, pl.queue_keepout)
            if d.min() < _queue_gap(cfg):
                continue
        if any(_hull_gap(hull, h) < 2 * m + 2 * cfg.robot_radius for h in pl.hulls):
            continue
        pl.groups.append(pl.add(pts))
        pl.hulls.append(hull)
        return True
    return False


def _group_anchor(
    rng: np.random.Generator, pl: _Placement
) -> tuple[np.ndarray | None, float | None]:
    """Where the first group must stand near (goal or queue tail) and how near [m], if at all."""
    if pl.hulls or pl.goal is None:
        return None, None
    head, tail = pl.p.group_near_goal, pl.p.group_near_tail if pl.queue else None
    if head is not None and tail is not None:
        if rng.random() < 0.5:
            head = None
        else:
            tail = None
    if tail is not None:
        return pl.people[pl.queue[-1]], tail
    if head is not None:
        return pl.goal, head
    return None, None


def _reads_as_queue(goal: np.ndarray, members: np.ndarray) -> bool:
    """Whether a pair stands like a queue of two: within 1 m of the goal, one behind the other.

    The rule (``costmap/MODEL.md``): two people near a goal whose line points at it (within 60°)
    queue for it; side by side they talk. Scenes never call such a pair a group.
    """
    if len(members) != 2 or region_distance(goal[None], members)[0] >= 1.0:
        return False
    axis = members[1] - members[0]
    radial = members.mean(axis=0) - goal
    denom = np.linalg.norm(axis) * np.linalg.norm(radial)
    return bool(denom > 1e-9 and abs(axis @ radial) / denom > 0.5)


def _baseline_crosses(goal: np.ndarray, pl: _Placement, hull: np.ndarray, spec: GridSpec) -> bool:
    """Whether the planner with no social map, people as obstacles, crosses the group ``hull``."""
    from costmap.planner import plan

    people = np.asarray(pl.people).reshape(-1, 2)
    start = spec.world_to_cell(np.zeros((1, 2)))
    end = spec.world_to_cell(goal[None])
    cells = plan(
        np.zeros((spec.size, spec.size)),
        (int(start[0][0]), int(start[1][0])),
        (int(end[0][0]), int(end[1][0])),
        people_cells=spec.world_to_cell(people),
    )
    if cells is None:
        return False
    path = densify(spec.cell_to_world(cells[:, 0], cells[:, 1]), 0.05)
    return path_enters_region(path, hull)


def _place_goal_behind_group(rng: np.random.Generator, pl: _Placement, spec: GridSpec) -> bool:
    for _ in range(_MAX_TRIES):
        hull = pl.hulls[int(rng.integers(len(pl.hulls)))]
        c = hull.mean(axis=0)
        u = c / np.linalg.norm(c)
        reach = np.linalg.norm(hull - c, axis=1).max()
        goal = (
            c
            + u * (reach + rng.uniform(1.5, 6.0))
            + np.array([-u[1], u[0]]) * rng.uniform(-0.3, 0.3) * reach
        )
        if not pl.inside(goal) or np.linalg.norm(goal) < pl.p.min_goal_distance:
            continue
        if any(region_distance(goal[None], h)[0] < pl.p.goal_group_clearance for h in pl.hulls):
            continue
        if any(_reads_as_queue(goal, pl.people_of(g)) for g in pl.groups):
            continue
        line = densify(np.vstack([np.zeros(2), goal]), 0.05)
        if path_enters_region(line, hull) and (
            not pl.p.baseline_crosses_group or _baseline_crosses(goal, pl, hull, spec)
        ):
            pl.goal = goal
            return True
    return False


def _place_free_goal(rng: np.random.Generator, pl: _Placement) -> bool:
    for _ in range(_MAX_TRIES):
        goal = rng.uniform(-pl.limit, pl.limit, size=2)
        if np.linalg.norm(goal) < pl.p.min_goal_distance:
            continue
        if any(region_distance(goal[None], h)[0] < pl.p.goal_group_clearance for h in pl.hulls):
            continue
        if any(_reads_as_queue(goal, pl.people_of(g)) for g in pl.groups):
            continue
        pl.goal = goal
        return True
    return False


def _place_goal_near_group(
    rng: np.random.Generator, pl: _Placement, near: tuple[float, float]
) -> bool:
    """The goal ``near`` from one group's hull, on any side of it, clear of the other groups."""
    for _ in range(_MAX_TRIES):
        k = int(rng.integers(len(pl.hulls)))
        hull = pl.hulls[k]
        c = hull.mean(axis=0)
        a = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(a), np.sin(a)])
        reach = float(np.max((hull - c) @ u))
        goal = c + u * (max(reach, 0.0) + rng.uniform(*near))
        d = region_distance(goal[None], hull)[0]
        if not near[0] <= d <= near[1]:
            continue
        if not pl.inside(goal) or np.linalg.norm(goal) < pl.p.min_goal_distance:
            continue
        others = [h for i, h in enumerate(pl.hulls) if i != k]
        if any(region_distance(goal[None], h)[0] < near[0] for h in others):
            continue
        if any(_reads_as_queue(goal, pl.people_of(g)) for g in pl.groups):
            continue
        pl.goal = goal
        return True
    return False


def _place_passer_by(rng: np.random.Generator, pl: _Placement) -> bool:
    cfg = pl.p.label
    gap = pl.p.passer_gap
    for _ in range(_MAX_TRIES):
        p = rng.uniform(-pl.limit, pl.limit, size=2)
        if np.linalg.norm(p) < 1.0:
            continue
        if pl.people and np.min(np.linalg.norm(np.asarray(pl.people) - p, axis=1)) < gap:
            continue
        if pl.goal is not None and np.linalg.norm(pl.goal - p) < gap:
            continue
        if pl.goal is not None and pl.p.passer_path_gap > 0:
            d, _ = polyline_nearest(p[None], np.vstack([np.zeros(2), pl.goal]))
            if d[0] < pl.p.passer_path_gap:
                continue
        if pl.queue_keepout is not None:
            d, _ = polyline_nearest(p[None], pl.queue_keepout)
            if d[0] < gap:
                continue
        if any(region_distance(p[None], h)[0] < 2 * cfg.group_margin + 1.0 for h in pl.hulls):
            continue
        pl.add(p)
        return True
    return False


def sample_scene(rng: np.random.Generator, params: SceneParams, spec: GridSpec = GRID) -> Scene:
    """Draw one scene with ``params``; deterministic for a given generator state.

    Raises:
        SceneError: when nothing fits after many tries (parameters that cannot fit the grid).
    """
    for _ in range(_MAX_TRIES):
        pl = _Placement(params, spec)
        if params.queue is not None and not _place_queue(rng, pl):
            continue
        if params.groups is not None:
            gp = params.groups
            k = int(rng.integers(gp.n_groups[0], gp.n_groups[1] + 1))
            sizes = rng.integers(gp.n_people[0], gp.n_people[1] + 1, size=k)
            if not all(_place_group(rng, pl, int(n)) for n in sizes):
                continue
        if pl.goal is None and params.goal:
            if params.goal_near_group is not None and pl.hulls:
                placed = _place_goal_near_group(rng, pl, params.goal_near_group)
            elif params.goal_crosses_group and pl.hulls:
                placed = _place_goal_behind_group(rng, pl, spec)
            else:
                placed = _place_free_goal(rng, pl)
            if not placed:
                continue
        lo, hi = params.passers_by
        n_pass = int(rng.integers(lo, hi + 1))
        if not all(_place_passer_by(rng, pl) for _ in range(n_pass)):
            continue
        return Scene(np.asarray(pl.people).reshape(-1, 2), pl.goal, pl.queue, tuple(pl.groups))
    msg = f"could not place a scene with {params} in {_MAX_TRIES} tries"
    raise SceneError(msg)


def generate_test_set(name: str, n: int | None = None, seed: int | None = None) -> list[Scene]:
    """Generate the evaluation set ``name`` (queue, groups or mixed) of the paper's Table 1.

    Args:
        name: one of ``TEST_SETS``.
        n: number of scenes (default: the paper's count); the first n of the full set.
        seed: override the set's fixed seed.
    """
    if name not in TEST_SETS:
        msg = f"unknown test set {name!r}; choose one of {', '.join(TEST_SETS)}"
        raise SceneError(msg)
    params, count, fixed_seed = TEST_SETS[name]
    rng = np.random.default_rng(fixed_seed if seed is None else seed)
    return [sample_scene(rng, params) for _ in range(count if n is None else n)]


# The paper's mixture (``--mixture paper``; the weights before the limits'): the test families with
# wider ranges and distractors (passers-by 2.5 m clear, curved queues drifting at most 1.2 m at
# their tail).
_PAPER: tuple[tuple[float, SceneParams], ...] = (
    (
        0.22,
        SceneParams(
            queue=QueueParams(n_people=(1, 15)),
            passers_by=(0, 3),
            passer_gap=2.5,
            min_goal_distance=1.5,
        ),
    ),
    (
        0.10,
        SceneParams(
            queue=QueueParams(
                n_people=(2, 12),
                spacing=(0.5, 2.2),
                lateral=0.6,
                bend=(0.0, 1.2),
                bend_at_tail=True,
            ),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
        ),
    ),
    (
        0.18,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            passers_by=(0, 3),
            passer_gap=2.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        0.20,
        SceneParams(
            queue=QueueParams(n_people=(1, 10)),
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 7)),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        # a group beside the head of the queue, where the U is closed; goals up to the grid's edge
        0.15,
        SceneParams(
            queue=QueueParams(n_people=(1, 10)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
            edge_margin=0.6,
        ),
    ),
    (0.05, SceneParams(passers_by=(0, 4), passer_gap=2.5, min_goal_distance=1.0)),
    (
        0.05,
        SceneParams(
            groups=GroupParams(n_groups=(0, 3), n_people=(2, 7)),
            goal=False,
            passers_by=(1, 4),
            passer_gap=2.5,
        ),
    ),
    (
        0.05,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(1, 5),
            passer_gap=2.5,
            goal_group_clearance=1.0,
            min_goal_distance=1.5,
        ),
    ),
)


# The mixture for the limits (weights in %; the shipped weights): the paper's families with
# sparse and curved queues, groups by the goal and by a queue's tail added (costmap/MODEL.md).
_LIMITS: tuple[tuple[float, SceneParams], ...] = (
    (
        # the paper's queues
        12,
        SceneParams(queue=QueueParams(n_people=(1, 15)), passers_by=(0, 3), min_goal_distance=1.5),
    ),
    (
        # short queues (1-3) alone: two people in line at the goal are a queue, not a pair
        5,
        SceneParams(queue=QueueParams(n_people=(1, 3)), passers_by=(0, 2), min_goal_distance=1.5),
    ),
    (
        # short queues (1-4) with small groups by the head: the shape of a pair or a trio at the
        # goal decides queue or group
        6,
        SceneParams(
            queue=QueueParams(n_people=(1, 4), spacing=(0.5, 2.0)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 3)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
        ),
    ),
    (
        # sparse queues: gaps up to 3 m are one queue (passers-by keep 3.5 m from everyone)
        7,
        SceneParams(
            queue=QueueParams(n_people=(2, 9), spacing=(1.4, 3.0), lateral=0.5),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # curved queues, drifting up to 3 m sideways over 10 m, a little wider
        5,
        SceneParams(
            queue=QueueParams(n_people=(2, 14), spacing=(0.5, 2.2), lateral=0.4, bend=(0.0, 3.0)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # groups, the goal behind one of them
        15,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            passers_by=(0, 3),
            goal_group_clearance=1.0,
        ),
    ),
    (
        # pairs talking, the goal behind one of them: a pair in line with the goal beyond 1 m
        # is a group, not a queue of two
        5,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 2)),
            goal_crosses_group=True,
            passers_by=(0, 2),
            goal_group_clearance=1.0,
        ),
    ),
    (
        # groups, the goal right beside one of them (not a queue)
        6,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 6)),
            goal_near_group=(0.4, 1.2),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # queues and groups anywhere
        12,
        SceneParams(
            queue=QueueParams(n_people=(1, 10), spacing=(0.5, 2.0)),
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 7)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        # a group beside the head (where the U is closed) or the tail of the queue; goals up to
        # the grid's edge
        22,
        SceneParams(
            queue=QueueParams(n_people=(1, 10), spacing=(0.5, 2.5), bend=(0.0, 1.5)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
            group_near_tail=3.0,
            edge_margin=0.6,
        ),
    ),
    (2, SceneParams(passers_by=(0, 5), min_goal_distance=1.0)),
    (
        2,
        SceneParams(
            groups=GroupParams(n_groups=(0, 3), n_people=(2, 7)), goal=False, passers_by=(1, 4)
        ),
    ),
    (
        1,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(1, 5),
            goal_group_clearance=1.0,
            min_goal_distance=1.5,
        ),
    ),
)


#: Training mixtures by name (``socialnav train --mixture``): ``limits`` made the shipped weights.
MIXTURES: dict[str, tuple[tuple[float, SceneParams], ...]] = {"paper": _PAPER, "limits": _LIMITS}

#: The mixture of the shipped weights, the default of ``socialnav train --mixture``.
DEFAULT_MIXTURE = "limits"


def training_scene(rng: np.random.Generator, mixture: str = DEFAULT_MIXTURE) -> Scene:
    """One scene from the training mixture ``mixture`` (see ``MIXTURES``)."""
    families = MIXTURES[mixture]
    weights = np.array([w for w, _ in families])
    k = int(rng.choice(len(weights), p=weights / weights.sum()))
    return sample_scene(rng, families[k][1])
