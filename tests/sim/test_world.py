"""The simulated world: layouts from seeds, the queue's service, the sensor models, the metrics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.records import Scan
from sim.episode import (
    ROBOT_RADIUS,
    V_MAX,
    CutIns,
    _in_group,
    _join_point,
    _Robot,
    proxemic_cost,
)
from sim.sensing import CameraModel, LaserModel
from sim.world import (
    ENTER_CLEAR,
    NEWCOMER_SPEED,
    QUEUE_ROOM,
    SCENARIOS,
    QueueSpec,
    make_world,
)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_same_seed_lays_out_the_same_world(name):
    a, b, c = make_world(name, 3), make_world(name, 3), make_world(name, 4)
    assert np.array_equal(a.positions(), b.positions())
    assert a.robot_start == b.robot_start
    assert np.array_equal(a.goal, b.goal)
    for _ in range(50):
        a.step(0.1, np.array(a.robot_start[:2]), np.zeros(2))
        b.step(0.1, np.array(b.robot_start[:2]), np.zeros(2))
    assert np.array_equal(a.positions(), b.positions())
    assert not (np.array_equal(a.goal, c.goal) and a.robot_start == c.robot_start)


def test_unknown_scenario_is_refused():
    with pytest.raises(ValueError, match="unknown scenario 'lobby'; choose from queue-front"):
        make_world("lobby", 0)


def test_the_robot_joins_the_way_up_to_the_counter_at_45_degrees_behind_whoever_stands_on_it():
    goal, up = np.array([10.0, 2.0]), np.array([-0.6, 0.8])  # the way up runs off up-left
    side = np.array([0.8, 0.6])  # across it
    nobody = np.zeros((0, 4))
    # 3 m up the way and 1 m off it, on either side: it joins the way 2 m up
    for sign in (1.0, -1.0):
        join = _join_point(goal, up, goal + 3.0 * up + sign * side, nobody)
        assert join == pytest.approx(goal + 2.0 * up)
    # on the way already (0.3 m off or less), or nearer the counter than 0.5 m once across
    assert _join_point(goal, up, goal + 3.0 * up + 0.25 * side, nobody) is None
    assert _join_point(goal, up, goal + 1.4 * up + 1.0 * side, nobody) is None
    robot = goal + 3.0 * up + 1.0 * side
    # someone standing on the way (0.6 m off it) more than 0.3 m behind its join point: their
    # place, it does not join ahead of them
    there = np.array([[*(goal + 2.4 * up + 0.6 * side), 0.0, 0.0]])
    assert _join_point(goal, up, robot, there) is None
    # standing within 0.3 m of the point, or 0.7 m off the way, or walking (0.6 m/s): it joins
    for xy, v in (
        (goal + 2.2 * up, 0.0),
        (goal + 4.0 * up + 0.7 * side, 0.0),
        (goal + 4.0 * up, 0.6),
    ):
        person = np.array([[*xy, *(v * -up)]])
        assert _join_point(goal, up, robot, person) == pytest.approx(goal + 2.0 * up)


def test_queue_places_are_one_spacing_apart_from_the_service_point():
    w = make_world("queue-back", 5)
    q = w.queue
    arcs = sorted(float(q.arc(p.xy)[1][0]) for p in w.people if p.role == "queue")
    assert arcs == pytest.approx([(k + 1) * q.spacing for k in range(len(arcs))], abs=1e-9)
    # the line's arc length and its points agree
    spec = QueueSpec(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]), 1.0, 5.0, 10.0, np.zeros(2))
    assert spec.at([1.0, 5.0]).tolist() == [[1.0, 0.0], [3.0, 2.0]]
    d, s = spec.arc(np.array([[3.5, 2.0]]))
    assert d[0] == pytest.approx(0.5)
    assert s[0] == pytest.approx(5.0)
    assert spec.approach.tolist() == [1.0, 0.0]  # the way up: along the first segment
    # a line heading off at 3-4-5 from its service point
    spec = QueueSpec(np.array([[1.0, 1.0], [-5.0, 9.0]]), 1.0, 5.0, 10.0, np.zeros(2))
    assert spec.approach == pytest.approx([-0.6, 0.8])


def _settle(w, seconds, robot):
    end = w.t + seconds
    while w.t < end:
        w.step(0.1, robot, np.zeros(2))


def _arcs(w, people):
    return [float(w.queue.arc(p.xy)[1][0]) for p in people]


def test_the_head_is_served_and_the_rest_move_up():
    w = make_world("queue-back", 5)
    q = w.queue
    w.next_arrival = math.inf  # nobody new: count the moves
    first = sorted((p for p in w.people if p.role == "queue"), key=lambda p: _arcs(w, [p])[0])
    far = np.array([-1.0, -5.0])  # the robot out of the way
    w.next_call = 0.05  # the head is called at once, then nobody for a while
    _settle(w, 0.1, far)
    w.next_call = math.inf
    _settle(w, 15.0, far)
    assert w.served == 1
    assert first[0] not in w.people
    # the others one place up each
    assert _arcs(w, first[1:]) == pytest.approx(
        [(k + 1) * q.spacing for k in range(len(first) - 1)], abs=0.02
    )


def test_people_in_line_move_up_at_their_walking_pace():
    # a 2.6 m step takes 2.2 s at 1.2 m/s; at the half pace people once moved up at, 4.4 s of
    # the 6.4 s between calls, the line's head stood two places from the counter
    w = make_world("queue-back", 2)
    q = w.queue
    w.next_arrival = math.inf
    second = sorted((p for p in w.people if p.role == "queue"), key=lambda p: _arcs(w, [p])[0])[1]
    far = np.array([-1.0, -5.0])
    w.next_call = 0.05  # the head is called in the first step; the second sets off at once
    for _ in range(10):
        w.step(0.1, far, np.zeros(2))
    assert 2 * q.spacing - _arcs(w, [second])[0] == pytest.approx(second.speed * 1.0, abs=1e-9)
    steps = math.ceil((q.spacing - second.speed) / (second.speed * 0.1))
    for _ in range(steps):
        w.step(0.1, far, np.zeros(2))
    assert _arcs(w, [second])[0] == pytest.approx(q.spacing, abs=1e-9)
    assert w.t < q.service  # in its place before the next call


@pytest.mark.parametrize("name", ["queue-front", "queue-side", "queue-back", "mix"])
def test_every_line_keeps_pace_with_its_counter(name):
    # a step of one spacing at the slowest pace anyone in line may have (the first ones' or a
    # newcomer's) takes less than the time between calls: the line is back in its places
    # before the next call, whatever the seed
    for seed in range(100):
        w = make_world(name, seed)
        slowest = min(NEWCOMER_SPEED[0], *(p.speed for p in w.people if p.role == "queue"))
        assert w.queue.spacing / slowest < w.queue.service


def test_people_behind_the_robot_in_line_keep_behind_it():
    w = make_world("queue-back", 5)
    q = w.queue
    w.next_call = w.next_arrival = math.inf
    waiting = sorted(w.people, key=lambda p: _arcs(w, [p])[0])
    # the robot steps into line just behind the second person: the ones behind it make room,
    # one place back each
    robot = q.at(2.4 * q.spacing)[0]
    _settle(w, 12.0, robot)
    assert w.line(robot)[2] is None
    behind = waiting[2:]
    assert _arcs(w, behind) == pytest.approx(
        [(k + 4) * q.spacing for k in range(len(behind))], abs=0.02
    )
    # the head is served; the robot stays where it is: nobody passes it, they wait a spacing
    # behind it
    w.next_call = w.t
    _settle(w, 0.1, robot)
    w.next_call = math.inf
    _settle(w, 15.0, robot)
    assert w.served == 1
    assert _arcs(w, behind) == pytest.approx(
        [(k + 3.4) * q.spacing for k in range(len(behind))], abs=0.02
    )


def _line_with_a_newcomer(at):
    """``queue-back`` 5 (3 waiting, spacing 1.57 m), no calls or arrivals, and a newcomer on
    its way standing on the line ``at`` spacings behind the last one."""
    w = make_world("queue-back", 5)
    w.next_call = w.next_arrival = math.inf
    q = w.queue
    last = 3 * q.spacing
    new = w.add("queue", q.at(last + at * q.spacing)[0], speed=1.2)
    return w, new, last


def test_a_cut_in_is_on_someone_who_waited_before_the_robot_stepped_into_line():
    away = np.array([0.0, 5.0])
    # the newcomer stands a spacing behind the last: its place, which it takes in the first
    # step; then the robot steps in half a spacing behind the last, in front of it
    w, new, last = _line_with_a_newcomer(1.0)
    watch = CutIns(w)
    _settle(w, 0.1, away)
    assert new.joined is not None
    robot = w.queue.at(last + 0.5 * w.queue.spacing)[0]
    assert not watch.check(w, away)  # not in line: nothing to count
    watch.note(w)
    w.step(0.1, robot, np.zeros(2))
    assert watch.check(w, robot)  # 0.78 m ahead of someone who was waiting: a cut-in
    # the newcomer two spacings behind: the robot steps in first, so their place is behind it,
    # one spacing back, where they stand already; they take it in the robot's step, after it
    w, new, last = _line_with_a_newcomer(2.0)
    watch = CutIns(w)
    _settle(w, 0.1, away)
    assert new.joined is None  # its place was a spacing ahead of it
    robot = w.queue.at(last + 1.0 * w.queue.spacing)[0]
    watch.note(w)
    w.step(0.1, robot, np.zeros(2))
    assert new.joined is not None and w.line(robot)[-2:] == [None, new]
    assert not watch.check(w, robot)
    assert watch.waiting == {p.id for p in w.people if p is not new}


def test_a_newcomer_waits_until_nobody_stands_where_it_enters():
    w = make_world("queue-back", 5)
    w.next_call = math.inf
    w.next_arrival = 0.0  # due at once
    robot = w.queue.entrance + np.array([ENTER_CLEAR - 0.1, 0.0])  # the robot parked there
    before = len(w.people)
    _settle(w, 5.0, robot)
    assert len(w.people) == before  # it waits, unseen, as a passer-by does
    robot = w.queue.entrance + np.array([ENTER_CLEAR + 0.1, 0.0])
    _settle(w, 0.1, robot)
    (new,) = w.people[before:]
    assert new.role == "queue" and new.joined is None
    assert np.linalg.norm(new.xy - robot) > ENTER_CLEAR


def test_camera_sees_the_field_of_view_and_not_behind_a_nearer_person():
    cam = CameraModel()
    pose = (0.0, 0.0, 0.0)
    people = np.array(
        [
            [3.0, 0.0],  # straight ahead
            [6.0, 0.05],  # behind the first: hidden
            [3.0, 3.0],  # 45° to the left: outside the 31.5° half field of view
            [-2.0, 0.0],  # behind the camera
            [3.0, -1.2],  # 21.8° to the right: seen
            [0.3, 0.0],  # nearer than 0.5 m: too near to be seen whole
        ]
    )
    assert cam.visible(people, pose).tolist() == [True, False, False, False, True, False]
    turned = (0.0, 0.0, math.pi / 4)
    assert cam.visible(people, turned)[2]


def test_camera_noise_and_misses_are_reproducible_and_sized():
    cam = CameraModel()
    people = np.array([[2.0, 0.0]])
    a = cam.observe(people, (0.0, 0.0, 0.0), 1, np.random.default_rng(1))
    b = cam.observe(people, (0.0, 0.0, 0.0), 1, np.random.default_rng(1))
    assert np.array_equal(a[0].xy, b[0].xy)
    rng = np.random.default_rng(0)
    errors = [
        np.linalg.norm(o.xy - people[0])
        for _ in range(2000)
        for o in cam.observe(people, (0.0, 0.0, 0.0), 1, rng)
    ]
    sigma = cam.sigma[0] + 2.0 * cam.sigma[1]  # 0.022 m at 2 m
    assert 1900 <= len(errors) <= 2000  # a 2 % miss rate within reach
    # Rayleigh: the median radial error is σ·√(2 ln 2)
    assert np.median(errors) == pytest.approx(sigma * math.sqrt(2 * math.log(2)), rel=0.08)


def test_laser_ranges_to_a_wall_and_a_leg():
    walls = np.array([[[5.0, -10.0], [5.0, 10.0]]])
    scan, tf = LaserModel(sigma=0.0).scan(
        np.array([[3.0, 0.0]]), walls, (0.0, 0.0, 0.0), 7, np.random.default_rng(0)
    )
    assert isinstance(scan, Scan)
    mid = len(scan.ranges) // 2  # the ray straight ahead, from the laser 0.202 m in front
    assert scan.ranges[mid] == pytest.approx(3.0 - 0.15 - 0.202, abs=1e-5)
    up = round((math.radians(60.0) - scan.angle_min) / scan.angle_increment)
    assert scan.ranges[up] == pytest.approx((5.0 - 0.202) / math.cos(math.radians(60.0)), abs=1e-3)
    assert tf.translation[:2].tolist() == pytest.approx([0.202, 0.0])


def test_legs_just_outside_the_laser_field_still_meet_its_last_ray_and_legs_behind_none():
    laser = LaserModel(sigma=0.0)
    no_walls = np.zeros((0, 2, 2))
    # the laser at the origin (the base 0.202 m behind it); legs 2 m away at 111° from its
    # axis: their 0.15 m radius reaches 4.3° either side, over the last ray at 110°
    o = np.array([0.202, 0.0])
    edge = o + 2.0 * np.array([math.cos(math.radians(111.0)), math.sin(math.radians(111.0))])
    behind = o + np.array([-2.0, 0.0])
    scan, _ = laser.scan(
        np.array([edge, behind]), no_walls, (0.0, 0.0, 0.0), 7, np.random.default_rng(0)
    )
    hit = np.flatnonzero(np.isfinite(scan.ranges))
    assert hit.max() == len(scan.ranges) - 1  # the last ray, at +110°, meets the edge legs
    assert scan.ranges[-1] == pytest.approx(
        2.0 * math.cos(math.radians(1.0))
        - math.sqrt(0.15**2 - (2.0 * math.sin(math.radians(1.0))) ** 2),
        abs=1e-5,
    )
    assert hit.min() > len(scan.ranges) // 2  # nothing on the right: those behind meet no ray
    alone, _ = laser.scan(edge[None], no_walls, (0.0, 0.0, 0.0), 7, np.random.default_rng(0))
    np.testing.assert_array_equal(scan.ranges, alone.ranges)


def test_group_hull_and_pair_segment():
    trio = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 2.0]])
    assert _in_group(np.array([1.0, 0.5]), trio)
    assert not _in_group(np.array([1.0, -0.1]), trio)
    pair = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert _in_group(np.array([1.0, 0.2]), pair)
    assert not _in_group(np.array([1.0, 0.4]), pair)  # beside the pair, not between
    assert not _in_group(np.array([2.2, 0.0]), pair)  # beyond one of them


def test_proxemic_layer_is_move_bases_gaussian():
    cost = proxemic_cost(np.array([[0.1, 0.1]]))  # a cell centre
    assert cost.max() == pytest.approx(77 / 254)
    # 0.4 m to the side (two cells): 77/254 · exp(-0.16 / 0.5)
    from costmap.grid import GRID

    r, c = GRID.world_to_cell(np.array([[0.5, 0.1]]))
    assert cost[r[0], c[0]] == pytest.approx(77 / 254 * math.exp(-0.16 / 0.5))
    assert cost.min() == 0.0  # cut off far away


def test_collision_monitor_stops_for_someone_in_front_only():
    robot = _Robot((0.0, 0.0, 0.0))
    gap = ROBOT_RADIUS + 0.2 + 0.35
    assert robot.blocked_ahead(np.array([[gap - 0.05, 0.0]]))
    assert not robot.blocked_ahead(np.array([[gap + 0.05, 0.0]]))
    assert not robot.blocked_ahead(np.array([[0.5, 0.6]]))  # beside, passing
    assert not robot.blocked_ahead(np.array([[-0.5, 0.0]]))  # behind


def test_the_robot_gives_way_to_someone_walking_to_its_path_end_first():
    robot = _Robot((0.0, 0.0, 0.0))
    end, left = np.array([2.0, 0.0]), 2.0  # 2 m of path left: 2 / 0.6 = 3.33 s away
    # heading for it from 3 m at 1.2 m/s: there in 2.5 s
    assert robot.gives_way(np.array([[2.0, 3.0, 0.0, -1.2]]), end, left)
    # passing 0.9 m beside it: gives way; 1.1 m: does not
    assert robot.gives_way(np.array([[2.9, 3.0, 0.0, -1.2]]), end, left)
    assert not robot.gives_way(np.array([[3.1, 3.0, 0.0, -1.2]]), end, left)
    # walking away from it, or too slow to walk (0.4 m/s), or standing: no
    assert not robot.gives_way(np.array([[2.0, 3.0, 0.0, 1.2]]), end, left)
    assert not robot.gives_way(np.array([[2.0, 1.0, 0.0, -0.4]]), end, left)
    assert not robot.gives_way(np.array([[2.0, 1.0, 0.0, 0.0]]), end, left)
    # there only after the robot (and its 1 s margin): from 6 m at 1.2 m/s is 5 s > 4.33 s
    assert not robot.gives_way(np.array([[2.0, 6.0, 0.0, -1.2]]), end, left)
    assert robot.gives_way(np.array([[2.0, 5.0, 0.0, -1.2]]), end, left)  # 4.17 s
    # far from the end of its path (4 m or more) or at it, it drives on
    assert not robot.gives_way(np.array([[2.0, 3.0, 0.0, -1.2]]), end, 4.0)
    assert not robot.gives_way(np.array([[2.0, 3.0, 0.0, -1.2]]), end, 0.3)


def test_giving_way_stops_the_robot_then_it_drives_on():
    robot = _Robot((0.0, 0.0, 0.0))
    robot.path = np.stack([np.linspace(0.0, 2.0, 21), np.zeros(21)], axis=1)
    robot.v = V_MAX
    newcomer = np.array([[2.0, 3.0, 0.0, -1.2]])
    for _ in range(7):  # decelerates at 1 m/s² from 0.6 m/s: stopped after 0.6 s (+ rounding)
        robot.control(np.zeros((0, 2)), 0.1, newcomer)
    assert robot.v == 0.0
    x = robot.xy[0]
    assert x == pytest.approx(0.1 * (0.5 + 0.4 + 0.3 + 0.2 + 0.1))
    standing = np.array([[2.0, 0.6, 0.0, 0.0]])  # arrived, standing beside the path
    robot.control(np.zeros((0, 2)), 0.1, standing)
    assert robot.v == pytest.approx(0.1) and robot.xy[0] > x


def test_a_look_back_is_a_half_turn_on_the_spot_toward_the_people_it_knows():
    robot = _Robot((1.0, 2.0, 0.0))
    robot.v = 0.6
    # bearings +45° and -71.6° (summed: -26.6°: the right); the third is beyond 8 m
    known = np.array([[2.0, 3.0], [2.0, -1.0], [1.0, 11.0]])
    robot.look_back(known)
    assert robot.turn == -math.pi
    path = np.array([[1.0 + 0.1 * k, 2.0] for k in range(30)])  # straight on, as before
    robot.path = path
    nobody = np.zeros((0, 4))
    for _ in range(26):  # 26 steps of 0.12 rad, stopped where it stood
        robot.control(np.zeros((0, 2)), 0.1, nobody)
    assert robot.v == 0.0 and robot.xy.tolist() == [1.0, 2.0]
    assert robot.yaw == pytest.approx(-26 * 0.12)
    robot.control(np.zeros((0, 2)), 0.1, nobody)  # the last 0.0016 rad
    assert robot.turn == 0.0 and abs(robot.yaw) == pytest.approx(math.pi)
    robot.control(np.zeros((0, 2)), 0.1, nobody)  # then it turns back to its path first
    assert abs(robot.w) == pytest.approx(1.2) and robot.v == 0.0
    # nobody known: to the left
    robot = _Robot((0.0, 0.0, 0.0))
    robot.look_back(np.zeros((0, 2)))
    assert robot.turn == math.pi


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_planners_wall_lattice_is_the_pointwise_distance(name):
    from sim.episode import _CELLS, _XS, _YS

    world = make_world(name, 4)
    lo = world.walls.reshape(-1, 2).min(0)
    hi = world.walls.reshape(-1, 2).max(0)
    rng = np.random.default_rng(1)
    # inside the walls, and far enough out that part of the grid leaves the wall raster
    for xy in [*rng.uniform(lo, hi, (5, 2)), hi + 8.0, lo - 9.5]:
        lattice = world.wall_distance_lattice(_XS + xy[0], _YS + xy[1])
        pointwise = world.wall_distance(_CELLS + xy).reshape(lattice.shape)
        np.testing.assert_array_equal(lattice, pointwise)
    assert np.isin(1.0, world.wall_distance_lattice(_XS + hi[0] + 8.0, _YS))  # beyond: 1 m


def test_a_newcomer_finding_the_line_full_is_turned_away():
    w = make_world("queue-back", 5)
    w.next_call = math.inf
    q = w.queue
    n = sum(p.role == "queue" for p in w.people)
    u = (q.line[1] - q.line[0]) / np.linalg.norm(q.line[1] - q.line[0])
    robot = q.line[0] + 3.0 * np.array([-u[1], u[0]])  # beside the counter, out of line
    for room, admitted in ((n + 0.5, 0), (n + 1.0, 1)):  # the line ends before / at the place
        w2 = make_world("queue-back", 5)
        w2.next_call = math.inf
        w2.next_arrival = 0.0
        w2.queue = replace(q, line=np.vstack([q.line[0], q.line[0] + room * q.spacing * u]))
        assert w2.has_room(n * q.spacing) and w2.has_room((n + 1) * q.spacing) == bool(admitted)
        w2.step(0.1, robot, np.zeros(2))
        assert sum(p.role == "queue" for p in w2.people) == n + admitted
        assert w2.turned_away == 1 - admitted
        assert w2.next_arrival > w2.t  # the next one is due later either way
    # a place on the line but by a wall has no room: a line straight into the south wall
    assert w.walls[0].tolist() == [[-2.0, -6.0], [14.0, -6.0]]
    w.queue = replace(q, line=np.array([[6.0, -1.0], [6.0, -6.0]]))
    # (the walls' distance is read off a 5 cm raster: a cell either side of QUEUE_ROOM)
    assert w.has_room(5.0 - QUEUE_ROOM - 0.05) and not w.has_room(5.0 - QUEUE_ROOM + 0.05)
