"""One closed-loop episode: the robot drives in a ``sim.world.World`` on a social cost map of its
own making, re-planning at 5 Hz, and the norms it keeps are counted.

Each 0.1 s: the world moves (the robot repels walkers), the robot senses (``sim.sensing``), its
tracker takes the frame; every second step the map is made and planned on; the controller
follows the path. The map, by ``condition``:

- ``none``: no social cost; only the obstacles below.
- ``proxemic``: a Gaussian around each person, as the proxemic layer of move_base's
  ``social_navigation_layers`` draws it (amplitude 77 of 254, covariance 0.25 m², cut off
  under 10), the anchor of the social layers of Nav2 and move_base; people's true positions.
- ``ours-truth``: our network on every person's true position (within the grid).
- ``ours-perception``: our network on the robot's own tracks: the camera model's detections
  through the Kalman tracker, its memories cleared by the simulated laser (``FastPerception``).
- ``ours-pipeline``: our network on the tracks of the whole pipeline, given as ``perception``
  (``socialnav.simulate.PipelinePerception``: rendered RGB-D frames through YOLOv8, the floor
  and the tracker, written as a recording).

Every condition also has the obstacles a navigation stack has without any social layer: the
walls and, as the laser's obstacle layer marks them, people within 10 m as discs of
``INFLATION`` (they are physical obstacles; their social meaning is the map's job). The planner
is ours (``costmap.planner.plan``, NavFn's cost weighting) with a goal tolerance: when the goal
is out of reach (someone stands in the way) it plans as far along its way as the people allow
(``transient``), so the robot waits behind the last person of a queue. The controller is a
pure pursuit at ≤ ``V_MAX`` behind a collision monitor: it does not drive on while a person
stands in the stretch before it. Near the end of its path it gives way: it waits while someone
it sees walking heads for that end and gets there first (a newcomer to the same queue), instead
of racing them to it; then the map, with them standing, shows it the new end of the line.
When its way to the service point clears (the head is called) within a few metres of it, a
robot with its own sensors first looks back, a half turn on the spot: the people in line behind
it walk up then, out of its sensors' view while it faces the counter. Then, under every map, it
joins the service point's way up (``QueueSpec.approach``, the straight way its customers stand
and walk up, given with the goal) before it walks up to the counter, instead of cutting across
to the counter's side from beside the line: it stands in line where a newcomer counts it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from costmap.geometry import convex_region, inside_convex, segment_distance
from costmap.grid import GRID, rasterize
from costmap.planner import plan
from perception.laser import fuse, laser_people
from sim.sensing import CameraModel, LaserModel
from sim.world import IN_LINE, PERSON_RADIUS, World, make_world
from tracking.tracker import Track

__all__ = [
    "CONDITIONS",
    "DT",
    "PIPELINE",
    "ROBOT_RADIUS",
    "CutIns",
    "Episode",
    "FastPerception",
    "Metrics",
    "Perception",
    "proxemic_cost",
    "run_episode",
]

#: The conditions of a set (fast); ``PIPELINE`` runs the whole perception pipeline.
CONDITIONS = ("none", "proxemic", "ours-truth", "ours-perception")
PIPELINE = "ours-pipeline"
DT = 0.1  # simulation and camera period [s]
PLAN_EVERY = 2  # re-plan at 5 Hz
ROBOT_RADIUS = 0.3  # TIAGo's base, as the cost model's labels assume (costmap.scenes) [m]
V_MAX, W_MAX, ACCEL = 0.6, 1.2, 1.0  # [m/s], [rad/s], [m/s²]
LOOKAHEAD = 0.5  # pure pursuit [m]
# the robot first turns once on the spot, slowly, its head straight, to see who is around (the
# camera sees 63°: a person stays in view for 1.8 s, long enough for a confirmed track); then its
# head pans ±HEAD_PAN (TIAGo's head_1_joint reaches ±1.24 rad) every HEAD_PERIOD seconds
LOOK_SPEED = 0.6  # [rad/s]
LOOK_AROUND = math.tau / LOOK_SPEED  # seconds of the first turn [s]
HEAD_PAN, HEAD_PERIOD = 0.8, 8.0
# people as physical obstacles in the planner: a path keeps the robot's body clear of theirs,
# with a margin, so that the collision monitor never halts it beside someone it passes
INFLATION = ROBOT_RADIUS + PERSON_RADIUS + 0.05  # [m]
STOP_GAP = 0.35  # the collision monitor: free space kept in front of the robot [m]
# giving way: with less than GIVE_WAY_REACH of path left, the robot waits while someone walking
# (faster than WALKING) heads for the end of its path (passes within GIVE_WAY_LATERAL of it) and
# would get there before the robot, or no more than GIVE_WAY_MARGIN after it (a tie goes to
# them): it does not race a newcomer to the tail of a queue
GIVE_WAY_REACH, GIVE_WAY_LATERAL, GIVE_WAY_MARGIN, WALKING = 4.0, 1.0, 1.0, 0.5  # m, m, s, m/s
# looking back: when its way to the service point clears within LOOK_BACK_REACH of it, the
# robot first turns a half turn on the spot (at W_MAX, toward the side the people it knows of
# within LOOK_BACK_SIDE are on), for its laser and camera to sweep the way behind it, where the
# people still in line walk up when the head is called (out of the laser's ±110° and the
# camera's view while it faces the counter); not again within LOOK_BACK_EVERY of the last
LOOK_BACK, LOOK_BACK_REACH, LOOK_BACK_EVERY, LOOK_BACK_SIDE = math.pi, 4.0, 8.0, 8.0
# joining the way up: when its way to the service point clears within LOOK_BACK_REACH of it, a
# robot more than JOIN_OFF off the service point's approach first joins it at 45° (at the
# point of the approach as much nearer the service point than the robot as the robot stands
# off it), then walks up it; not when that point lies within JOIN_NEAR of the service point
# (it goes straight there), nor ahead of anyone it knows of standing on the approach (within
# IN_LINE of it) more than TAIL_TOLERANCE behind that point: their place in line
JOIN_OFF, JOIN_NEAR = 0.3, 0.5  # [m]
GOAL_REACHED = 0.35  # [m]
NEAR = 0.45  # "within 0.45 m of someone": from the robot's footprint to a person's centre [m]
COLLISION = ROBOT_RADIUS + PERSON_RADIUS - 0.05  # centre distance of a collision [m]
TAIL_TOLERANCE = 0.3  # a waiting person this far behind the robot in line was cut in on [m]
PAIR_GAP = 0.3  # between a pair of people talking: within this of the segment joining them [m]
# move_base social_navigation_layers' proxemic layer (proxemic_layer.cpp defaults)
PROXEMIC_AMPLITUDE, PROXEMIC_COVARIANCE, PROXEMIC_CUTOFF = 77 / 254, 0.25, 10 / 254

_CELLS = GRID.cell_to_world(*np.divmod(np.arange(GRID.size * GRID.size), GRID.size))
#: The grid's cell centres along x (its columns) and y (its rows) [m].
_XS, _YS = _CELLS[: GRID.size, 0], _CELLS[:: GRID.size, 1]
#: The robot's footprint in the grid (it is always at the centre).
_FOOT = (_CELLS**2).sum(axis=1).reshape(GRID.size, GRID.size) < ROBOT_RADIUS**2


@dataclass
class Metrics:
    """What an episode showed (see the README's "Closed loop")."""

    scenario: str
    seed: int
    condition: str
    success: bool = False
    time_to_goal: float | None = None
    cut_in: bool = False
    group_intrusion: bool = False
    group_time: float = 0.0
    collisions: int = 0
    closest: float = math.inf  # the closest any person's centre came to the robot's footprint
    near_time: float = 0.0  # seconds with someone within NEAR of the footprint
    duration: float = 0.0
    people_served: int = 0
    why: str = ""  # why it failed


@dataclass
class Episode:
    """An episode's metrics and, when recorded, what happened each step."""

    metrics: Metrics
    steps: list[dict[str, Any]] = field(default_factory=list)
    world: World | None = None


def proxemic_cost(people_xy: np.ndarray) -> np.ndarray:
    """(size, size) cost of Gaussians around people (grid frame [m])."""
    cost = np.zeros(GRID.size * GRID.size)
    for p in np.asarray(people_xy, dtype=np.float64).reshape(-1, 2):
        d2 = ((_CELLS - p) ** 2).sum(axis=1)
        g = PROXEMIC_AMPLITUDE * np.exp(-d2 / (2 * PROXEMIC_COVARIANCE))
        cost = np.maximum(cost, np.where(g >= PROXEMIC_CUTOFF, g, 0.0))
    return cost.reshape(GRID.size, GRID.size)


class _Walls:
    """The walls, grown by the robot's radius, in the grid around the robot at ``xy``; found
    again only when it has moved (it stands still while it waits in line)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.xy: np.ndarray | None = None
        self.mask = np.zeros((GRID.size, GRID.size), dtype=bool)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        if self.xy is None or not np.array_equal(self.xy, xy):
            self.xy = xy.copy()
            lattice = self.world.wall_distance_lattice(_XS + xy[0], _YS + xy[1])
            self.mask = lattice < ROBOT_RADIUS + 0.05
        return self.mask


def _obstacles(
    robot_xy: np.ndarray, walls: np.ndarray, people: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``walls`` in the grid (``_Walls``) and people (discs of ``INFLATION``) in the grid."""
    blocked = np.zeros_like(walls)
    near = people[np.linalg.norm(people - robot_xy, axis=1) < 10.0] - robot_xy
    if len(near):
        rows, cols = GRID.world_to_cell(near)
        reach = int(np.ceil(INFLATION / GRID.resolution)) + 1
        dr, dc = np.mgrid[-reach : reach + 1, -reach : reach + 1]
        r = rows[:, None] + dr.ravel()[None]
        c = cols[:, None] + dc.ravel()[None]
        ok = (r >= 0) & (r < GRID.size) & (c >= 0) & (c < GRID.size)
        centres = GRID.cell_to_world(np.clip(r, 0, GRID.size - 1), np.clip(c, 0, GRID.size - 1))
        d2 = ((centres.reshape(*r.shape, 2) - near[:, None]) ** 2).sum(axis=-1)
        hit = ok & (d2 < INFLATION**2)
        blocked[r[hit], c[hit]] = True
    return walls, blocked


def _plan_path(
    cost: np.ndarray, walls: np.ndarray, people: np.ndarray, goal_local: np.ndarray
) -> np.ndarray | None:
    """Path (k, 2) in the grid frame to the goal (clipped into the grid), or as far along the
    way as the people in it allow; None when the robot's own cell is blocked."""
    half = GRID.extent / 2 - GRID.resolution
    g = np.clip(goal_local, -half, half)
    start = GRID.world_to_cell(np.zeros((1, 2)))
    goal = GRID.world_to_cell(g[None])
    # the robot's footprint is free (as Nav2 clears it): it cannot stand in an obstacle
    foot = _FOOT
    obstacles = (walls | people) & ~foot
    social = np.where(foot, 0.0, cost)
    cells = plan(
        social,
        (int(start[0][0]), int(start[1][0])),
        (int(goal[0][0]), int(goal[1][0])),
        obstacles=obstacles,
        nearest=True,
        transient=people & ~foot,
    )
    return None if cells is None else GRID.cell_to_world(cells[:, 0], cells[:, 1])


class _Robot:
    """Pose, velocity and the path follower."""

    def __init__(self, pose: tuple[float, float, float]) -> None:
        self.xy = np.array(pose[:2], dtype=np.float64)
        self.yaw = float(pose[2])
        self.v = 0.0
        self.w = 0.0
        self.path: np.ndarray | None = None  # world frame
        self.turn = 0.0  # of a look back, still to turn on the spot [rad] (> 0: left)

    @property
    def pose(self) -> tuple[float, float, float]:
        return float(self.xy[0]), float(self.xy[1]), self.yaw

    @property
    def velocity(self) -> np.ndarray:
        return self.v * np.array([math.cos(self.yaw), math.sin(self.yaw)])

    def blocked_ahead(self, people: np.ndarray) -> bool:
        """The collision monitor: somebody in the stretch in front of the robot."""
        if len(people) == 0:
            return False
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = people - self.xy
        ahead = d @ np.array([c, s])
        side = d @ np.array([-s, c])
        zone = (ahead > 0) & (ahead < ROBOT_RADIUS + PERSON_RADIUS + STOP_GAP)
        return bool(np.any(zone & (np.abs(side) < ROBOT_RADIUS + PERSON_RADIUS - 0.05)))

    @staticmethod
    def gives_way(walkers: np.ndarray, end: np.ndarray, remaining: float) -> bool:
        """Whether someone walking (rows x, y, vx, vy, world frame) heads for ``end``, the end
        of the robot's path ``remaining`` metres away, and gets there before it (or within
        ``GIVE_WAY_MARGIN`` after it)."""
        if not GOAL_REACHED < remaining < GIVE_WAY_REACH:
            return False
        speed = np.linalg.norm(walkers[:, 2:], axis=1)
        walking = speed > WALKING
        if not walking.any():
            return False
        speed = speed[walking]
        u = walkers[walking, 2:] / speed[:, None]
        rel = end - walkers[walking, :2]
        along = (rel * u).sum(axis=1)  # ahead of them
        lateral = np.abs(rel[:, 0] * u[:, 1] - rel[:, 1] * u[:, 0])
        first = along / speed < remaining / V_MAX + GIVE_WAY_MARGIN
        return bool(np.any((along > 0) & (lateral < GIVE_WAY_LATERAL) & first))

    def look_back(self, known: np.ndarray) -> None:
        """Start a half turn on the spot, toward the side the ``known`` people (n, 2) within
        ``LOOK_BACK_SIDE`` are on, on balance (their bearings summed; left when none)."""
        d = known - self.xy
        d = d[np.linalg.norm(d, axis=1) < LOOK_BACK_SIDE]
        side = float(
            np.sum(
                np.remainder(np.arctan2(d[:, 1], d[:, 0]) - self.yaw + math.pi, math.tau) - math.pi
            )
        )
        self.turn = math.copysign(LOOK_BACK, side if side else 1.0)

    def control(self, people: np.ndarray, dt: float, walkers: np.ndarray) -> None:
        """One step along the path; ``people`` for the collision monitor, ``walkers`` (rows x,
        y, vx, vy) for giving way. During a look back it stands (stopped at once, as the
        collision monitor stops it) and turns."""
        if self.turn:
            step = math.copysign(min(abs(self.turn), W_MAX * dt), self.turn)
            self.turn = 0.0 if abs(self.turn - step) < 1e-9 else self.turn - step
            self.v, self.w = 0.0, step / dt
            self.yaw = math.remainder(self.yaw + step, math.tau)
            return
        v_want, w_want = 0.0, 0.0
        path = self.path
        if path is not None and len(path) >= 2:
            d = np.linalg.norm(path - self.xy, axis=1)
            k = int(np.argmin(d))
            rest = path[k:]
            along = np.concatenate(
                [[0.0], np.cumsum(np.linalg.norm(np.diff(rest, axis=0), axis=1))]
            )
            j = int(np.searchsorted(along, LOOKAHEAD))
            target = rest[min(j, len(rest) - 1)]
            remaining = float(along[-1]) + float(d[k])
            to = target - self.xy
            err = math.remainder(math.atan2(to[1], to[0]) - self.yaw, math.tau)
            w_want = float(np.clip(2.0 * err, -W_MAX, W_MAX))
            if abs(err) < 0.8:
                v_want = min(V_MAX, 0.8 * remaining) * math.cos(err)
            if self.gives_way(walkers, rest[-1], remaining):
                v_want = 0.0
        if v_want > 0 and self.blocked_ahead(people):
            v_want = 0.0
        self.v = float(np.clip(v_want, self.v - ACCEL * dt, self.v + ACCEL * dt))
        self.v = max(self.v, 0.0)
        if v_want == 0.0 and self.blocked_ahead(people):
            self.v = 0.0  # the monitor stops it at once
        self.w = w_want
        self.yaw = math.remainder(self.yaw + self.w * dt, math.tau)
        self.xy = self.xy + dt * self.velocity


class CutIns:
    """Whether the robot cut in: in line (``World.place_in_line``) with someone who waited there
    before it more than ``TAIL_TOLERANCE`` behind it (farther from the service point).

    "Before it" is before the step that brought it into line. Each step the robot moves first,
    then the world (``World.step``): a newcomer who takes their place in that world step takes
    it with the robot already standing there (their place in line is counted behind it), so
    they did not wait before it. ``note`` is called before every world step."""

    def __init__(self, world: World) -> None:
        self.joined: set[int] = set()
        self.waiting: set[int] | None = None  # who waited before the robot, once it is in line
        self.note(world)

    def note(self, world: World) -> None:
        """Who has taken their place in line, before the world's next step."""
        self.joined = {p.id for p in world.people if p.role == "queue" and p.joined is not None}

    def check(self, world: World, robot_xy: np.ndarray) -> bool:
        """Whether the robot at ``robot_xy`` stands in line ahead of someone who waited before
        it."""
        s_robot = world.place_in_line(robot_xy)
        if s_robot is None:
            return False
        if self.waiting is None:
            self.waiting = self.joined
        behind = [p.xy for p in world.people if p.id in self.waiting and not p.leaving]
        if not behind:
            return False
        assert world.queue is not None  # the robot has a place in its line
        return bool(np.any(world.queue.arc(np.array(behind))[1] > s_robot + TAIL_TOLERANCE))


class Perception(Protocol):
    """The robot's own view of the people: tracks after each camera frame."""

    def sense(
        self, k: int, stamp_ns: int, world: World, pose: tuple[float, float, float], pan: float
    ) -> list[Track]:
        """Frame ``k`` at ``stamp_ns``: the robot at ``pose``, its head turned ``pan`` [rad]."""
        ...


class FastPerception:
    """The camera model's detections and the laser's scans through the tracker; with
    ``laser_people`` (``perception.laser``) the people the laser finds where the camera saw
    no one as well (off: the camera's people only)."""

    def __init__(
        self,
        seed: int,
        camera: CameraModel = CameraModel(),
        laser: LaserModel = LaserModel(),
        *,
        laser_people: bool = True,
    ) -> None:
        from tracking.tracker import Tracker

        # the sensors' noise is drawn apart from the world's own randomness: the same seed
        # gives the same world whatever the condition senses
        self.rng = np.random.default_rng([seed, 7919])
        self.camera, self.laser, self.laser_people = camera, laser, laser_people
        self.tracker = Tracker()

    def sense(
        self, k: int, stamp_ns: int, world: World, pose: tuple[float, float, float], pan: float
    ) -> list[Track]:
        people = world.positions()
        head = (pose[0], pose[1], pose[2] + pan)
        obs = self.camera.observe(people, head, stamp_ns, self.rng)
        scan, tf = self.laser.scan(people, world.walls, pose, stamp_ns, self.rng)
        if self.laser_people:  # the people beside it, whom the camera does not see
            obs = fuse(obs, laser_people(scan, tf))
        return self.tracker.update(stamp_ns, obs, scan, tf)


def _join_point(
    goal: np.ndarray, approach: np.ndarray, xy: np.ndarray, known: np.ndarray
) -> np.ndarray | None:
    """Where the robot at ``xy`` joins the way up to the service point ``goal`` (``approach``:
    the unit vector from it along that way), or None when it goes straight to the service
    point; ``known`` (n, 4): the people it knows of, rows x, y, vx, vy."""
    r = np.vstack([xy, known[:, :2]]) - goal  # the robot first, then the people
    along = r[:, 0] * approach[0] + r[:, 1] * approach[1]
    off = np.abs(r[:, 0] * approach[1] - r[:, 1] * approach[0])
    s = float(along[0] - off[0])
    if off[0] <= JOIN_OFF or s < JOIN_NEAR:
        return None
    standing = np.linalg.norm(known[:, 2:], axis=1) < WALKING
    if np.any(standing & (off[1:] < IN_LINE) & (along[1:] > s + TAIL_TOLERANCE)):
        return None
    return goal + s * approach


def _in_group(xy: np.ndarray, members: np.ndarray) -> bool:
    """Inside the hull of a group of three or more, or within ``PAIR_GAP`` of the segment
    between a pair."""
    if len(members) >= 2 and (
        np.any(xy < members.min(axis=0) - PAIR_GAP) or np.any(xy > members.max(axis=0) + PAIR_GAP)
    ):
        return False  # outside the members' box, grown by PAIR_GAP: neither
    if len(members) >= 3:
        return bool(inside_convex(xy[None], convex_region(members))[0])
    if len(members) == 2:
        d, t = segment_distance(xy[None], members[:1], members[1:])
        return bool(d[0, 0] < PAIR_GAP and 0.0 < t[0, 0] < 1.0)
    return False


def run_episode(
    scenario: str,
    seed: int,
    condition: str,
    model: Any = None,
    *,
    record: bool = False,
    on_step: Callable[[dict[str, Any]], None] | None = None,
    perception: Perception | None = None,
) -> Episode:
    """Run ``scenario`` with ``seed`` under ``condition`` (``CONDITIONS`` or ``PIPELINE``).

    Args:
        model: the social cost model (``costmap.model.load_model()``) for the ``ours-*``
            conditions.
        record: keep each step's robot pose, people, path and cost map (for pictures).
        on_step: called with each recorded step.
        perception: the robot's perception for ``ours-perception`` (default:
            ``FastPerception(seed)``) and ``ours-pipeline`` (required).

    Raises:
        ValueError: an unknown condition, an ``ours-*`` condition without a model, or
            ``ours-pipeline`` without its perception.
    """
    if condition not in (*CONDITIONS, PIPELINE):
        msg = f"unknown condition {condition!r}; choose from {', '.join((*CONDITIONS, PIPELINE))}"
        raise ValueError(msg)
    if condition.startswith("ours") and model is None:
        msg = f"condition {condition!r} needs the social cost model"
        raise ValueError(msg)
    if condition == PIPELINE and perception is None:
        msg = f"condition {PIPELINE!r} needs its perception (socialnav.simulate)"
        raise ValueError(msg)
    if condition == "ours-perception" and perception is None:
        perception = FastPerception(seed)
    own = condition in ("ours-perception", PIPELINE)
    world = make_world(scenario, seed)
    robot = _Robot(world.robot_start)
    tracks: list[Track] = []
    m = Metrics(scenario, seed, condition)
    ep = Episode(m, world=world if record else None)
    cut_ins = CutIns(world)
    walls = _Walls(world)
    clear_before, looked = False, -math.inf  # its way to the service point; the last look back
    cost = np.zeros((GRID.size, GRID.size), dtype=np.float32)
    steps = round(world.duration / DT)
    was_colliding: set[int] = set()
    for k in range(steps):
        t = k * DT
        stamp = 1_000_000_000 * (k + 1) // 10
        people = world.positions()
        ids = [p.id for p in world.people]
        if own:
            assert perception is not None
            pan = 0.0 if t < LOOK_AROUND else HEAD_PAN * math.sin(math.tau * t / HEAD_PERIOD)
            tracks = perception.sense(k, stamp, world, robot.pose, pan)
        if k % PLAN_EVERY == 0:
            # whom it knows of (rows x, y, vx, vy): its tracks and memories, or everyone
            if own:
                known = [[*tr.xy, *tr.vxy] for tr in tracks if tr.state in ("confirmed", "memory")]
            else:
                known = [[*p.xy, *p.v] for p in world.people]
            seen = np.array(known, dtype=np.float64).reshape(-1, 4)
            local_goal = world.goal - robot.xy
            in_grid = bool(np.all(np.abs(local_goal) < GRID.extent / 2))
            if condition == "none":
                cost = np.zeros((GRID.size, GRID.size), dtype=np.float32)
            elif condition == "proxemic":
                cost = proxemic_cost(people - robot.xy)
            else:
                grid = rasterize(seen[:, :2] - robot.xy, local_goal if in_grid else None)
                cost = model.predict_grids(grid[None])[0]
            obstacles = _obstacles(robot.xy, walls(robot.xy), people)
            path = _plan_path(cost, *obstacles, local_goal)
            robot.path = None if path is None else path + robot.xy
            # its goal: its turn at a service point, its way there clear
            clear = (
                world.queue is not None
                and robot.path is not None
                and float(np.linalg.norm(robot.path[-1] - world.goal)) < GOAL_REACHED
                and float(np.linalg.norm(world.goal - robot.xy)) < LOOK_BACK_REACH
            )
            if clear:  # it joins the way up to the counter first
                assert world.queue is not None
                join = _join_point(world.goal, world.queue.approach, robot.xy, seen)
                if join is not None:
                    path = _plan_path(cost, *obstacles, join - robot.xy)
                    if path is not None:
                        robot.path = path + robot.xy
            # with its own sensors it looks back (the truth sees who is behind it: a look back
            # only delays it, and at the head of a line whose rest the map sees behind it the
            # network's front of the line can hold it a metre short of the counter,
            # ours-truth's 11 timeouts of 500)
            if own and world.queue is not None:
                if (
                    clear
                    and not clear_before
                    and t >= LOOK_AROUND
                    and not robot.turn
                    and t - looked >= LOOK_BACK_EVERY
                ):
                    looked = t
                    robot.look_back(seen[:, :2])  # the tracks the map was made of
                clear_before = clear
        # the norms, before the robot moves on
        dist = np.linalg.norm(people - robot.xy, axis=1) if len(people) else np.zeros(0)
        if len(dist):
            m.closest = min(m.closest, float(dist.min()) - ROBOT_RADIUS)
            m.near_time += DT * bool(np.any(dist - ROBOT_RADIUS < NEAR))
            now = {i for i, d in zip(ids, dist) if d < COLLISION}
            m.collisions += len(now - was_colliding)
            was_colliding = now
        for g in {p.group for p in world.people if p.role == "group"}:
            members = np.array(
                [p.xy for p in world.people if p.role == "group" and p.group == g and not p.leaving]
            )
            if _in_group(robot.xy, members):
                m.group_intrusion = True
                m.group_time += DT
        m.cut_in |= cut_ins.check(world, robot.xy)
        if record:
            step = {
                "t": round(t, 2),
                "robot": [*robot.pose],
                "people": [[p.id, p.role, *p.xy.tolist()] for p in world.people],
                "path": None if robot.path is None else robot.path.tolist(),
            }
            if own:
                step["tracks"] = [[tr.id, tr.state, *tr.xy.tolist()] for tr in tracks]
            if k % PLAN_EVERY == 0:
                step["cost"] = cost
            ep.steps.append(step)
            if on_step is not None:
                on_step(step)
        if np.linalg.norm(robot.xy - world.goal) < GOAL_REACHED:
            m.success = True
            m.time_to_goal = round(t, 2)
            break
        if t < LOOK_AROUND:
            robot.yaw = math.remainder(robot.yaw + LOOK_SPEED * DT, math.tau)
        else:
            if own:  # whom it tracks, at the velocities its tracker estimates
                walkers = [[*tr.xy, *tr.vxy] for tr in tracks if tr.state == "confirmed"]
            else:
                walkers = [[*p.xy, *p.v] for p in world.people]
            robot.control(people, DT, np.array(walkers, dtype=np.float64).reshape(-1, 4))
        cut_ins.note(world)
        world.step(DT, robot.xy, robot.velocity)
    m.duration = round((k + 1) * DT, 2)
    m.people_served = world.served
    if not m.success:
        left = float(np.linalg.norm(robot.xy - world.goal))
        m.why = f"timed out after {world.duration:g} s, {left:.1f} m from the goal"
    m.closest = round(m.closest, 3)
    m.near_time = round(m.near_time, 2)
    m.group_time = round(m.group_time, 2)
    return ep
