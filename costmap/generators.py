"""Scene generators: deterministic functions of a ``np.random.Generator`` that place queues,
groups, passers-by and the goal (every orientation drawn freely); the test sets and the training
scenes drawn from the tables of ``costmap.scene_params``."""

from __future__ import annotations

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
from costmap.scene_params import (
    DEFAULT_MIXTURE,
    MIXTURES,
    TEST_SETS,
    GroupParams,
    QueueParams,
    SceneParams,
)
from costmap.scenes import LabelConfig, Scene, tail_direction

__all__ = ["generate_test_set", "sample_scene", "training_scene"]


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

    def reads_as_queue(self, goal: np.ndarray) -> bool:
        """Whether a goal here would make some group read as a queue heading for it."""
        return any(_reads_as_queue(goal, self.people_of(g)) for g in self.groups)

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
        u = tail_direction(verts)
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
        if pl.reads_as_queue(goal):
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
        if pl.reads_as_queue(goal):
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
        if pl.reads_as_queue(goal):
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


def training_scene(rng: np.random.Generator, mixture: str = DEFAULT_MIXTURE) -> Scene:
    """One scene from the training mixture ``mixture`` (see ``MIXTURES``)."""
    families = MIXTURES[mixture]
    weights = np.array([w for w, _ in families])
    k = int(rng.choice(len(weights), p=weights / weights.sum()))
    return sample_scene(rng, families[k][1])
