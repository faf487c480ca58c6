"""The simulated floor: walls, a service point with its queue, groups talking, passers-by.

A ``World`` is made from a scenario's name and a seed (``make_world``) and stepped in time with
the robot's position (``World.step``); everything in it is deterministic from the seed. Units:
metres, seconds, the world frame (z up).

- **The queue** stands along a polyline from the service point (the robot's goal): person k
  waits at arc length (k + 1)·spacing from it, as the cost model's training scenes place them
  (``costmap.generators``: the goal one spacing in front of the head). Every ``service`` seconds
  the head is called: they walk to the service point and pass it (they leave the floor), and
  the others move up at their walking pace. Newcomers arrive from an entrance, walk there and
  join behind the last one standing in line; the robot, once in line, counts as one of them:
  people behind it keep ``spacing`` behind it and move up only as it does. People are polite:
  whoever the robot pushes in front of stays behind it.
- **Groups** of 2–6 stand on a circle, facing its centre; in some, one member leaves at a time
  of the seed's choosing and walks to an exit.
- **Walkers** (passers-by, newcomers on their way, leavers) move by the social-force model of
  Helbing & Molnár (1995) with the circular specification of Helbing et al. (2000): a drive to
  their desired velocity, an exponential repulsion from other people, the robot and the walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from costmap.geometry import polyline_nearest, segment_distance

__all__ = [
    "IN_LINE",
    "PERSON_RADIUS",
    "SCENARIOS",
    "Person",
    "QueueSpec",
    "World",
    "make_world",
]

#: A person's body as a disc [m] (the social force's radius; collisions are counted against it).
PERSON_RADIUS = 0.2
#: The scenarios ``make_world`` builds.
SCENARIOS = ("queue-front", "queue-side", "queue-back", "groups", "corridor", "mix")

# social force (Helbing et al. 2000, per unit mass): A [m/s²], B [m], relaxation time τ [s],
# anisotropy λ (how much a person behind counts)
SF_A, SF_B, SF_TAU, SF_LAMBDA = 2.1, 0.3, 0.5, 0.35
# people give a robot a wider berth than each other: its repulsion reaches farther
ROBOT_A, ROBOT_B, ROBOT_RADIUS = 4.0, 0.5, 0.3
WALL_A, WALL_B = 5.0, 0.1
ARRIVE = 0.25  # a walker is where it was going within this distance [m]
# the person served is done at the counter within this distance of its service point [m]: a
# robot waiting its turn 0.4 m from the point kept one aiming at 0.25 m from ever arriving
SERVED = 0.6
# a passer-by or a newcomer to the queue enters only when nobody, the robot included, stands
# this near where it enters [m] (a newcomer once appeared inside a robot parked there)
ENTER_CLEAR = 1.5
# a newcomer joins only where the next place in line is on the line and this far from every
# wall [m]: a queue that filled its hall turns newcomers away (before, it grew into the far wall
# and newcomers crowded at its end)
QUEUE_ROOM = 0.6
# newcomers' walking pace, drawn each [m/s]; in line they move up at it too
NEWCOMER_SPEED = (1.0, 1.3)
RASTER = 0.05  # cell of the walls' distance raster [m]
#: Within this of the queue's line the robot stands in line (``World.place_in_line``) [m].
IN_LINE = 0.65


@dataclass
class Person:
    """One person on the floor.

    Attributes:
        id: unique in the world, never reused (the index of the ground truth).
        role: ``queue``, ``group``, ``passer-by``.
        xy, v: position and velocity.
        target: where a walker is going (None: standing).
        speed: preferred walking speed [m/s].
        group: index of the person's group (``role == "group"``).
        joined: when they took their place in the queue (None: not yet).
        leaving: a group member walking away, a served person passing the service point.
    """

    id: int
    role: str
    xy: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(2))
    target: np.ndarray | None = None
    speed: float = 1.2
    group: int = -1
    joined: float | None = None
    leaving: bool = False


@dataclass(frozen=True)
class QueueSpec:
    """Where a queue stands: a polyline from the service point (its first vertex) backwards."""

    line: np.ndarray  # (k, 2), the service point first
    spacing: float
    service: float  # seconds between calls of the head
    arrivals: float  # mean seconds between newcomers
    entrance: np.ndarray  # where newcomers come from

    @cached_property
    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The line's segments, their lengths and the arc length at each vertex."""
        seg = np.diff(self.line, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        return seg, lengths, np.concatenate([[0.0], np.cumsum(lengths)])

    @property
    def length(self) -> float:
        """The line's length [m]."""
        return float(self._segments[2][-1])

    def at(self, s: float | np.ndarray) -> np.ndarray:
        """Point(s) at arc length ``s`` along the line (beyond its end: straight on)."""
        seg, lengths, cum = self._segments
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        u = seg[k] / lengths[k, None]
        return self.line[k] + (s - cum[k])[:, None] * u

    def arc(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance of points (n, 2) from the line, and their arc length along it."""
        return polyline_nearest(np.asarray(xy, dtype=np.float64).reshape(-1, 2), self.long_line)

    @cached_property
    def approach(self) -> np.ndarray:
        """The way up to the service point: the unit vector from it along which its customers
        stand and walk up (the line's first segment; part of the service point's pose, which a
        robot sent there is given with it)."""
        u = self.line[1] - self.line[0]
        return u / np.linalg.norm(u)

    @cached_property
    def long_line(self) -> np.ndarray:
        """The line run on 30 m beyond its last vertex (the approach behind any tail)."""
        u = self.line[-1] - self.line[-2]
        return np.vstack([self.line, self.line[-1] + 30.0 * u / np.linalg.norm(u)])


@dataclass
class World:
    """The floor and the people on it at time ``t``.

    Attributes:
        name: the scenario.
        walls: (m, 2, 2) wall segments.
        goal: the robot's goal (the service point when there is a queue).
        robot_start: (x, y, yaw) of the robot at t = 0.
        queue: where the queue stands (None without one).
        people: everybody on the floor now.
        duration: seconds the robot is given.
    """

    name: str
    seed: int
    walls: np.ndarray
    goal: np.ndarray
    robot_start: tuple[float, float, float]
    queue: QueueSpec | None
    people: list[Person]
    duration: float
    exits: np.ndarray
    rng: np.random.Generator
    groups: list[np.ndarray] = field(default_factory=list)  # centres
    leave_at: dict[int, float] = field(default_factory=dict)  # group → time one member leaves
    passers: list[tuple[float, np.ndarray, np.ndarray, float]] = field(default_factory=list)
    t: float = 0.0
    next_id: int = 0
    next_call: float = math.inf
    next_arrival: float = math.inf
    served: int = 0
    turned_away: int = 0  # newcomers who found the line full
    robot_turn: bool = False  # the robot is first in line: its turn
    _raster: tuple[np.ndarray, np.ndarray] | None = None

    def wall_distance(self, pts: np.ndarray) -> np.ndarray:
        """Distance from points (n, 2) to the nearest wall, read off a 5 cm raster of the floor
        made on first use (the walls do not move); beyond the raster's margin, 1 m."""
        if len(self.walls) == 0:
            return np.full(len(pts), np.inf)
        lo, raster = self._wall_raster()
        ij = np.floor((pts - lo) / RASTER + 0.5).astype(int)
        inside = (
            (ij[:, 0] >= 0)
            & (ij[:, 0] < raster.shape[1])
            & (ij[:, 1] >= 0)
            & (ij[:, 1] < raster.shape[0])
        )
        out = np.full(len(pts), 1.0)  # beyond the raster's margin: a metre or more
        out[inside] = raster[ij[inside, 1], ij[inside, 0]]
        return out

    def wall_distance_lattice(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """``wall_distance`` at every point (x, y) of ``xs`` × ``ys``, as (len(ys), len(xs)):
        the same values, with the raster's indices found per column and per row (the planner
        asks for a grid's 14,400 cells five times a second)."""
        if len(self.walls) == 0:
            return np.full((len(ys), len(xs)), np.inf)
        lo, raster = self._wall_raster()
        i = np.floor((np.asarray(xs, dtype=np.float64) - lo[0]) / RASTER + 0.5).astype(int)
        j = np.floor((np.asarray(ys, dtype=np.float64) - lo[1]) / RASTER + 0.5).astype(int)
        ok_i = (i >= 0) & (i < raster.shape[1])
        ok_j = (j >= 0) & (j < raster.shape[0])
        out = raster[np.clip(j, 0, raster.shape[0] - 1)][:, np.clip(i, 0, raster.shape[1] - 1)]
        return np.where(ok_j[:, None] & ok_i[None, :], out, 1.0)

    def _wall_raster(self) -> tuple[np.ndarray, np.ndarray]:
        if self._raster is None:
            lo = self.walls.reshape(-1, 2).min(0) - 1.0
            hi = self.walls.reshape(-1, 2).max(0) + 1.0
            xs = np.arange(lo[0], hi[0], RASTER)
            ys = np.arange(lo[1], hi[1], RASTER)
            gx, gy = np.meshgrid(xs, ys)
            cells = np.column_stack([gx.ravel(), gy.ravel()])
            d, _ = segment_distance(cells, self.walls[:, 0], self.walls[:, 1])
            self._raster = (lo, d.min(axis=1).reshape(gx.shape))
        return self._raster

    # --- the people -----------------------------------------------------------------------

    def add(self, role: str, xy: np.ndarray, **kw: object) -> Person:
        p = Person(self.next_id, role, np.asarray(xy, dtype=np.float64), **kw)  # type: ignore[arg-type]
        self.next_id += 1
        self.people.append(p)
        return p

    def positions(self) -> np.ndarray:
        return np.array([p.xy for p in self.people]).reshape(-1, 2)

    def line(self, robot_xy: np.ndarray | None) -> list[Person | None]:
        """Who waits in line, head first; ``None`` is the robot when it is in line."""
        if self.queue is None:
            return []
        waiting, arcs = self._waiting()
        entries: list[tuple[float, Person | None]] = list(zip(arcs.tolist(), waiting))
        place = None if robot_xy is None else self._place_in_line(robot_xy, arcs)
        if place is not None:
            entries.append((place, None))
        # the served person walks on to the service point: first whatever their arc
        entries.sort(key=lambda e: (not (e[1] is not None and e[1].leaving), e[0]))
        return [p for _, p in entries]

    def place_in_line(self, xy: np.ndarray, band: float = IN_LINE) -> float | None:
        """The arc length along the queue's line of ``xy`` when it stands in line: within
        ``band`` of the line and no farther back than a spacing and a metre behind the last one
        waiting; None when it does not."""
        return None if self.queue is None else self._place_in_line(xy, None, band)

    def _waiting(self) -> tuple[list[Person], np.ndarray]:
        """The people who took their place in line, and their arc lengths along it."""
        assert self.queue is not None
        waiting = [p for p in self.people if p.role == "queue" and p.joined is not None]
        xy = np.array([p.xy for p in waiting]).reshape(-1, 2)
        return waiting, self.queue.arc(xy)[1] if waiting else np.zeros(0)

    def _place_in_line(
        self, xy: np.ndarray, arcs: np.ndarray | None, band: float = IN_LINE
    ) -> float | None:
        """``place_in_line`` with the waiting people's arcs (None: looked up only when ``xy``
        is within ``band`` of the line)."""
        assert self.queue is not None
        d, s = self.queue.arc(xy)
        if d[0] >= band:
            return None
        if arcs is None:
            arcs = self._waiting()[1]
        last = float(arcs.max()) if len(arcs) else 0.0
        return float(s[0]) if s[0] <= last + self.queue.spacing + 1.0 else None

    # --- time -----------------------------------------------------------------------------

    def step(self, dt: float, robot_xy: np.ndarray, robot_v: np.ndarray) -> None:
        """Advance by ``dt``: the queue's calls and arrivals, groups' leavers, passers-by, and
        every walker's social force (the robot at ``robot_xy`` repels them)."""
        self.t += dt
        self._queue(robot_xy)
        for g, when in list(self.leave_at.items()):
            if self.t >= when:
                members = [p for p in self.people if p.role == "group" and p.group == g]
                if len(members) > 1:
                    far = max(members, key=lambda p: float(np.linalg.norm(p.xy - robot_xy)))
                    far.leaving = True
                    far.target = self.exits[int(self.rng.integers(len(self.exits)))]
                del self.leave_at[g]
        # a passer-by enters when it is due and nobody (the robot included) stands where it
        # enters; until then it waits there, unseen
        while self.passers and self.passers[0][0] <= self.t:
            _, a, b, speed = self.passers[0]
            if not self._clear(a, robot_xy):
                break
            self.passers.pop(0)
            self.add("passer-by", a.copy(), target=b.copy(), speed=speed)
        self._move(dt, robot_xy, robot_v)
        gone = [
            p
            for p in self.people
            if p.target is not None
            and (p.leaving or p.role == "passer-by")
            and np.linalg.norm(p.xy - p.target) < (SERVED if p.role == "queue" else ARRIVE)
        ]
        for p in gone:
            self.people.remove(p)
            self.served += p.role == "queue"

    def _clear(self, at: np.ndarray, robot_xy: np.ndarray) -> bool:
        """Whether nobody, the robot included, stands within ``ENTER_CLEAR`` of ``at``."""
        near = [robot_xy, *(p.xy for p in self.people)]
        return min(float(np.linalg.norm(at - q)) for q in near) >= ENTER_CLEAR

    def _queue(self, robot_xy: np.ndarray) -> None:
        q = self.queue
        if q is None:
            return
        order = self.line(robot_xy)
        self.robot_turn = bool(order) and order[0] is None
        if self.t >= self.next_call:
            self.next_call = self.t + q.service
            if order and order[0] is not None and not order[0].leaving:
                order[0].leaving = True
                order[0].target = q.line[0].copy()
        # places in line: behind the one in front, one spacing back, never ahead of the slot;
        # then the newcomers on their way, to the places behind the last, in order
        newcomers = [p for p in self.people if p.role == "queue" and p.joined is None]
        ahead, k = -math.inf, 0
        for p in [*order, *newcomers]:
            if p is None:  # the robot: whoever is behind it keeps behind it
                ahead = float(q.arc(robot_xy)[1][0])
                k += 1
                continue
            if p.leaving:
                continue
            ahead = max((k + 1) * q.spacing, ahead + q.spacing)
            p.target = q.at(ahead)[0]
            k += 1
            if p.joined is None and np.linalg.norm(p.xy - p.target) < 0.3:
                p.joined = self.t
        # a newcomer, like a passer-by, enters once nobody stands where it enters, and joins
        # only where the line has room for them: a full hall turns them away
        if self.t >= self.next_arrival and self._clear(q.entrance, robot_xy):
            self.next_arrival = self.t + float(self.rng.exponential(q.arrivals))
            s = max((k + 1) * q.spacing, ahead + q.spacing)
            if self.has_room(s):
                self.add("queue", q.entrance.copy(), speed=float(self.rng.uniform(*NEWCOMER_SPEED)))
            else:
                self.turned_away += 1

    def has_room(self, s: float) -> bool:
        """Whether the queue's place at arc length ``s`` lies on its line and at least
        ``QUEUE_ROOM`` from every wall."""
        q = self.queue
        if q is None:
            return False
        xy = q.at(s)
        return s <= q.length and float(self.wall_distance(xy)[0]) >= QUEUE_ROOM

    def _move(self, dt: float, robot_xy: np.ndarray, robot_v: np.ndarray) -> None:
        if not self.people:
            return
        xy = self.positions()
        n = len(self.people)
        for i, p in enumerate(self.people):
            if p.target is None:
                p.v = np.zeros(2)
                continue
            to = p.target - p.xy
            dist = float(np.linalg.norm(to))
            if p.role == "queue" and p.joined is not None and not p.leaving:
                # in line: straight to the place at their walking pace, no force needed
                step = min(dist, p.speed * dt)
                p.v = to / dist * step / dt if dist > 1e-9 else np.zeros(2)
                continue
            e = to / dist if dist > 1e-9 else np.zeros(2)
            force = (p.speed * e - p.v) / SF_TAU
            if n > 1:
                force += _repulsion(p.xy, e, np.delete(xy, i, axis=0), 2 * PERSON_RADIUS)
            force += _repulsion(
                p.xy, e, robot_xy[None], PERSON_RADIUS + ROBOT_RADIUS, ROBOT_A, ROBOT_B
            )
            force += _wall_force(p.xy, self.walls)
            v = p.v + dt * force
            top = 1.3 * p.speed
            sp = float(np.linalg.norm(v))
            p.v = v * (top / sp) if sp > top else v
        for p in self.people:
            p.xy = p.xy + dt * p.v


def _repulsion(
    xy: np.ndarray,
    e: np.ndarray,
    others: np.ndarray,
    radii: float,
    a: float = SF_A,
    b: float = SF_B,
) -> np.ndarray:
    """Helbing's circular repulsion from ``others`` (n, 2) with summed radii ``radii``."""
    d = xy - others
    dist = np.maximum(np.linalg.norm(d, axis=1), 1e-6)
    n = d / dist[:, None]
    cos = -(n @ e)  # 1 when the other is straight ahead
    w = SF_LAMBDA + (1 - SF_LAMBDA) * (1 + cos) / 2
    mag = a * np.exp((radii - dist) / b) * w
    return (mag[:, None] * n).sum(axis=0)


def _wall_force(xy: np.ndarray, walls: np.ndarray) -> np.ndarray:
    if len(walls) == 0:
        return np.zeros(2)
    d, u = segment_distance(xy[None], walls[:, 0], walls[:, 1])
    d, u = d[0], u[0]
    # the nearest point of each wall, to push away from
    a, b = walls[:, 0], walls[:, 1]
    near = a + u[:, None] * (b - a)
    n = xy - near
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-6)[:, None]
    mag = WALL_A * np.exp((PERSON_RADIUS - d) / WALL_B)
    return (mag[:, None] * n).sum(axis=0)


def _box(x0: float, x1: float, y0: float, y1: float) -> list[tuple[tuple[float, float], ...]]:
    return [
        ((x0, y0), (x1, y0)),
        ((x1, y0), (x1, y1)),
        ((x1, y1), (x0, y1)),
        ((x0, y1), (x0, y0)),
    ]


def make_world(name: str, seed: int) -> World:
    """The scenario ``name`` (one of ``SCENARIOS``) laid out by ``seed``.

    - ``queue-front|side|back``: a hall 16 m × 12 m, the service point at a counter on its east
      wall, a queue of 3–7 people (spacing 0.5–3 m) straight into the hall or along the south
      wall; the robot starts beside the counter (front), beside the queue's middle (side) or
      behind its tail (back), 3–6 m away.
    - ``groups``: a hall 20 m × 12 m, 2–4 groups of 2–6 between the robot and its goal.
    - ``corridor``: 3 m wide, 22 m long, 3–6 passers-by each way; the goal at its far end.
    - ``mix``: a queue (any approach), a group or two and passers-by in the queue's hall.

    Raises:
        ValueError: an unknown scenario name.
    """
    if name not in SCENARIOS:
        msg = f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}"
        raise ValueError(msg)
    rng = np.random.default_rng([seed, SCENARIOS.index(name)])
    if name.startswith("queue") or name == "mix":
        return _queue_world(name, seed, rng)
    if name == "groups":
        return _groups_world(seed, rng)
    return _corridor_world(seed, rng)


def _world(
    name: str, seed: int, rng: np.random.Generator, walls: list, goal, start, duration, exits
) -> World:
    return World(
        name=name,
        seed=seed,
        walls=np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2),
        goal=np.asarray(goal, dtype=np.float64),
        robot_start=start,
        queue=None,
        people=[],
        duration=duration,
        exits=np.asarray(exits, dtype=np.float64),
        rng=rng,
    )


def _queue_world(name: str, seed: int, rng: np.random.Generator) -> World:
    x0, x1, y0, y1 = -2.0, 14.0, -6.0, 6.0
    along_wall = bool(rng.random() < 0.4)
    spacing = float(rng.uniform(0.5, 3.0))
    n0 = int(rng.integers(3, max(3, min(7, int(10.0 / spacing))) + 1))
    if along_wall:  # service point near the south-east corner, the line along the south wall
        goal = np.array([x1 - 0.7, y0 + 0.8])
    else:
        goal = np.array([x1 - 0.7, float(rng.uniform(-2.5, 2.5))])
    heading = math.pi + (0.0 if along_wall else float(rng.uniform(-0.35, 0.35)))
    u = np.array([math.cos(heading), math.sin(heading)])
    line = np.vstack([goal, goal + 14.0 * u])
    approach = {"queue-front": "front", "queue-side": "side", "queue-back": "back"}.get(
        name, ("front", "side", "back")[int(rng.integers(3))]
    )
    normal = np.array([-u[1], u[0]])
    if along_wall:
        normal = np.array([0.0, 1.0])  # the hall's side of the line
    side = 1.0 if along_wall else float(rng.choice([-1.0, 1.0]))
    tail_s = (n0 + 1) * spacing
    if approach == "front":
        start = goal + u * rng.uniform(0.5, 1.5) + side * normal * rng.uniform(3.0, 5.0)
    elif approach == "side":
        start = goal + u * (tail_s / 2) + side * normal * rng.uniform(3.0, 5.0)
    else:
        start = goal + u * (tail_s + rng.uniform(3.0, 6.0)) + normal * rng.uniform(-0.5, 0.5)
    start = np.clip(start, [x0 + 0.8, y0 + 0.8], [x1 - 0.8, y1 - 0.8])
    yaw = math.atan2(*(goal - start)[::-1])
    entrance = np.array([x0 + 1.0, float(rng.uniform(y0 + 2, y1 - 2))])
    exits = [[x0 + 0.5, y1 - 0.5], [x0 + 0.5, y0 + 0.5]]
    duration = 30.0 + 12.0 * (n0 + 2)
    w = _world(name, seed, rng, _box(x0, x1, y0, y1), goal, (*start, yaw), duration, exits)
    service = float(rng.uniform(4.0, 8.0))
    # newcomers about as often as the head is served: the queue keeps its length, give or take
    q = QueueSpec(line, spacing, service, service * float(rng.uniform(0.8, 1.25)), entrance)
    w.queue = q
    for k in range(n0):
        xy = q.at((k + 1) * spacing)[0]
        w.add("queue", xy, target=xy.copy(), joined=0.0)
    w.next_call = float(rng.uniform(1.0, q.service))
    w.next_arrival = float(rng.exponential(q.arrivals))
    if name == "mix":
        for _ in range(int(rng.integers(1, 3))):
            _add_group(w, rng, (x0 + 2, 8.0, y0 + 2, y1 - 2), keep_clear=[start, *line[:1]])
        for _ in range(int(rng.integers(1, 4))):
            a = np.array([float(rng.uniform(x0 + 2, 10.0)), y0 + 0.5])
            b = np.array([float(rng.uniform(x0 + 2, 10.0)), y1 - 0.5])
            if rng.random() < 0.5:
                a, b = b, a
            w.passers.append((float(rng.uniform(0, 25)), a, b, float(rng.uniform(0.9, 1.4))))
        w.passers.sort(key=lambda p: p[0])
    return w


def _add_group(
    w: World, rng: np.random.Generator, area: tuple[float, float, float, float], keep_clear: list
) -> bool:
    x0, x1, y0, y1 = area
    for _ in range(100):
        n = int(rng.integers(2, 7))
        radius = 0.45 + 0.1 * n + float(rng.uniform(-0.05, 0.15))
        c = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if any(np.linalg.norm(c - k) < radius + 2.0 for k in keep_clear):
            continue
        if any(np.linalg.norm(c - g) < radius + 2.5 for g in w.groups):
            continue
        if w.queue is not None and w.queue.arc(c)[0][0] < radius + 1.5:
            continue
        a0 = float(rng.uniform(0, 2 * math.pi))
        g = len(w.groups)
        w.groups.append(c)
        for k in range(n):
            a = a0 + 2 * math.pi * k / n + float(rng.uniform(-0.2, 0.2))
            w.add("group", c + radius * np.array([math.cos(a), math.sin(a)]), group=g)
        if n > 2 and rng.random() < 0.5:
            w.leave_at[g] = float(rng.uniform(3.0, 30.0))
        return True
    return False


def _groups_world(seed: int, rng: np.random.Generator) -> World:
    x0, x1, y0, y1 = -2.0, 18.0, -6.0, 6.0
    start = np.array([x0 + 1.0, float(rng.uniform(-3, 3))])
    goal = np.array([x1 - 1.0, float(rng.uniform(-3, 3))])
    exits = [[x0 + 0.5, y1 - 0.5], [x1 - 0.5, y0 + 0.5], [x1 - 0.5, y1 - 0.5]]
    yaw = math.atan2(*(goal - start)[::-1])
    w = _world("groups", seed, rng, _box(x0, x1, y0, y1), goal, (*start, yaw), 90.0, exits)
    want = int(rng.integers(2, 5))
    # the first group on the straight line robot → goal, the others anywhere between
    mid = start + (goal - start) * float(rng.uniform(0.35, 0.65))
    _add_group(w, rng, (mid[0] - 0.3, mid[0] + 0.3, mid[1] - 0.3, mid[1] + 0.3), [start, goal])
    while len(w.groups) < want:
        if not _add_group(w, rng, (x0 + 3, x1 - 3, y0 + 1.8, y1 - 1.8), [start, goal]):
            break
    return w


def _corridor_world(seed: int, rng: np.random.Generator) -> World:
    x0, x1, half = -2.0, 20.0, 1.5
    start = np.array([x0 + 1.0, float(rng.uniform(-0.6, 0.6))])
    goal = np.array([x1 - 1.0, float(rng.uniform(-0.6, 0.6))])
    exits = [[x0 + 0.3, 0.0], [x1 - 0.3, 0.0]]
    w = _world("corridor", seed, rng, _box(x0, x1, -half, half), goal, (*start, 0.0), 90.0, exits)
    for _ in range(int(rng.integers(3, 7))):
        t = float(rng.uniform(0, 30))
        y = float(rng.uniform(-0.9, 0.9))
        a, b = np.array([x1 - 0.3, y]), np.array([x0 + 0.3, -y])
        if rng.random() < 0.35:  # some walk the robot's way, having started ahead of it
            a, b = np.array([float(rng.uniform(4, 10)), y]), np.array([x1 - 0.3, y])
        w.passers.append((t, a, b, float(rng.uniform(0.9, 1.4))))
    w.passers.sort(key=lambda p: p[0])
    return w
