import math

import numpy as np
import pytest

from calib.records import PersonObservation, Scan
from calib.transform import Transform, rpy_to_matrix
from perception.laser import LaserPeopleConfig, fuse, laser_people
from sampleworld.world import ray_circle

STEP = math.radians(1.0 / 3.0)
N = 661  # ±110°
A_MIN = -(N - 1) * STEP / 2


def scan_of(people=(), wall_x=None, radius=0.15):
    """A scan from the origin looking along +x: circles of ``radius`` at ``people`` and a wall
    along x = ``wall_x`` (nothing else within range)."""
    ang = A_MIN + STEP * np.arange(N)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    r = np.full(N, np.inf)
    if wall_x is not None:
        with np.errstate(divide="ignore"):
            r = np.where(d[:, 0] > 1e-9, wall_x / d[:, 0], np.inf)
    for c in people:
        r = np.minimum(r, ray_circle(np.zeros(2), d, np.asarray(c, float), radius))
    r = np.where(r > 25.0, np.inf, r)
    return Scan(0, "laser", A_MIN, STEP, r.astype(np.float32), 0.05, 25.0)


AT_ORIGIN = Transform(np.eye(3), np.zeros(3))


def test_a_person_before_a_wall_is_found_and_the_wall_is_not():
    (o,) = laser_people(scan_of([(2.0, 0.5)], wall_x=5.0), AT_ORIGIN)
    # the centroid of the visible arc lies R·π/4 ≈ 0.12 m in front of the centre; pushed
    # back by ``depth`` (0.1 m) it is within 2 cm of it
    assert np.linalg.norm(o.xy - [2.0, 0.5]) < 0.03
    np.testing.assert_allclose(o.cov, np.eye(2) * 0.1**2)
    assert o.score == LaserPeopleConfig().score
    assert laser_people(scan_of(wall_x=5.0), AT_ORIGIN) == []


def test_people_are_placed_in_the_world_frame():
    world_from_laser = Transform(rpy_to_matrix(0.0, 0.0, math.pi / 2), np.array([1.0, 2.0, 0.1]))
    (o,) = laser_people(scan_of([(3.0, 0.0)]), world_from_laser)
    assert np.linalg.norm(o.xy - [1.0, 5.0]) < 0.03  # 3 m along the laser's x, which is world y


def test_a_sliver_of_wall_between_two_people_is_no_one():
    # two people 0.5 m apart at 1.5 m leave a short piece of the wall at 3 m visible between
    # them (about 0.4 m of it): nearer returns beside it, so it does not stand clear
    found = laser_people(scan_of([(1.5, 0.25), (1.5, -0.25)], wall_x=3.0), AT_ORIGIN)
    assert len(found) == 2
    assert all(abs(o.xy[0] - 1.5) < 0.2 for o in found)


def test_nothing_at_the_edge_of_the_view_beyond_reach_or_of_the_wrong_size():
    # a wall seen only in the scan's first rays: short, but cut by the field of view
    ang = A_MIN + STEP * np.arange(N)
    r = np.full(N, np.inf)
    r[:8] = 2.0 / np.cos(ang[:8] - A_MIN)
    edge = Scan(0, "laser", A_MIN, STEP, r.astype(np.float32), 0.05, 25.0)
    assert laser_people(edge, AT_ORIGIN) == []
    assert laser_people(scan_of([(6.5, 0.0)]), AT_ORIGIN) == []  # reach 6 m
    assert len(laser_people(scan_of([(6.5, 0.0)]), AT_ORIGIN, LaserPeopleConfig(reach=7.0))) == 1
    assert laser_people(scan_of([(2.0, 0.0)], radius=0.4), AT_ORIGIN) == []  # 0.8 m: too wide
    assert laser_people(Scan.empty(), AT_ORIGIN) == []


def test_fuse_keeps_the_laser_only_where_the_camera_saw_no_one():
    def obs(x, y):
        return PersonObservation(0, np.array([x, y]), np.eye(2) * 0.01)

    camera = [obs(1.0, 0.0)]
    laser = [obs(1.3, 0.2), obs(2.0, 0.0), obs(0.0, 3.0)]
    kept = fuse(camera, laser)
    assert [o.xy.tolist() for o in kept] == [[1.0, 0.0], [2.0, 0.0], [0.0, 3.0]]
    assert fuse([], laser) == laser
    assert len(fuse(camera, laser, fuse_radius=1.1)) == 2


@pytest.mark.parametrize("seed", range(3))
def test_the_sims_queue_is_found_from_the_laser(seed):
    from sim.sensing import LaserModel
    from sim.world import make_world

    world = make_world("queue-side", seed)
    people = world.positions()
    scan, tf = LaserModel().scan(
        people, world.walls, world.robot_start, 0, np.random.default_rng(0)
    )
    found = np.array([o.xy for o in laser_people(scan, tf)])
    # every detection is a person (within 5 cm), and a person it finds once only
    d = np.linalg.norm(found[:, None] - people[None], axis=2)
    assert np.all(d.min(axis=1) < 0.05)
    assert len(set(d.argmin(axis=1))) == len(found)
