import numpy as np
import pytest

from costmap.errors import SceneError
from costmap.geometry import convex_region, inside_convex, polyline_nearest, region_distance
from costmap.grid import GRID
from costmap.scenes import (
    TEST_SETS,
    GroupParams,
    LabelConfig,
    QueueParams,
    Scene,
    SceneParams,
    generate_test_set,
    label,
    queue_polyline,
    sample_scene,
    training_scene,
)

CFG = LabelConfig()


def _axis_frame(scene):
    """Queue people in the queue's own frame: along the axis goal → tail, and across."""
    verts, _ = queue_polyline(scene)
    rel = verts - verts[0]
    # the generator's axis is not stored; recover it from the people's principal direction
    axis = np.linalg.svd(rel[1:] - rel[1:].mean(0))[2][0]
    axis = axis if (rel[-1] @ axis) > 0 else -axis
    normal = np.array([-axis[1], axis[0]])
    return rel @ axis, rel @ normal


def test_queue_generator_geometry_within_paper_ranges():
    rng = np.random.default_rng(3)
    params = SceneParams(queue=QueueParams(n_people=(6, 15)))
    angles = []
    for _ in range(40):
        s = sample_scene(rng, params)
        assert 6 <= len(s.queue) <= 15
        gaps = np.linalg.norm(np.diff(queue_polyline(s)[0], axis=0), axis=1)
        # neighbour distance: spacing 0.5–1.5 along the axis plus up to 1 m of lateral offset
        assert gaps.min() >= 0.5 - 1e-9 and gaps.max() <= np.hypot(1.5, 1.0) + 1e-9
        along, across = _axis_frame(s)
        assert np.all(np.diff(along) > 0)  # people in order from the goal
        assert np.ptp(across[1:]) <= 1.0 + 0.15  # ±0.5 m per side (axis fitted, so a margin)
        assert np.linalg.norm(s.goal) >= 3.0
        assert np.all(np.abs(s.people) <= 11.0) and np.all(np.abs(s.goal) <= 11.0)
        d, _ = polyline_nearest(np.zeros((1, 2)), queue_polyline(s)[0])
        assert d[0] > CFG.corridor_half_width + CFG.wall_thickness  # robot outside the queue
        angles.append(np.arctan2(*(s.people[s.queue[-1]] - s.goal)[::-1]))
    # free rotation: not just four axis-aligned orientations
    assert len(np.unique(np.round(np.rad2deg(angles) / 10))) > 15


def test_generators_are_deterministic():
    a = [training_scene(np.random.default_rng(7)) for _ in range(3)]
    b = [training_scene(np.random.default_rng(7)) for _ in range(3)]
    for x, y in zip(a, b):
        assert np.array_equal(x.people, y.people) and x.queue == y.queue and x.groups == y.groups


def test_group_scenes_sizes_and_goal_behind_a_group():
    scenes = generate_test_set("groups", n=15)
    for s in scenes:
        assert 1 <= len(s.groups) <= 5 and all(2 <= len(g) <= 7 for g in s.groups)
        assert not s.queue
        line = np.linspace(0, 1, 200)[:, None] * s.goal[None]
        crossed = False
        for g in s.groups:
            hull = convex_region(s.people[list(g)])
            crossed |= len(hull) == 2 or inside_convex(line, hull).any()
            assert not inside_convex(np.zeros((1, 2)), hull).any()
        assert crossed


def test_mixed_set_ranges():
    for s in generate_test_set("mixed", n=10):
        assert 2 <= len(s.queue) <= 9
        assert 1 <= len(s.groups) <= 3 and all(2 <= len(g) <= 4 for g in s.groups)
        members = {i for g in s.groups for i in g}
        assert not members & set(s.queue)


def test_group_near_goal_stands_beside_the_queue_head_but_clear_of_the_line():
    rng = np.random.default_rng(5)
    params = SceneParams(
        queue=QueueParams(n_people=(2, 8)),
        groups=GroupParams(n_groups=(1, 2), n_people=(2, 5)),
        group_near_goal=3.0,
        edge_margin=0.6,
    )
    gap = CFG.corridor_half_width + CFG.wall_thickness + CFG.group_margin + 2 * CFG.robot_radius
    for _ in range(30):
        s = sample_scene(rng, params)
        first = s.people[list(s.groups[0])]
        # the first group's hull within 3 m of the goal …
        assert region_distance(s.goal[None], convex_region(first))[0] <= 3.0 + 1e-9
        # … yet every member clear of the queue line (goal → first → … → last) by the gap
        d, _ = polyline_nearest(first, queue_polyline(s)[0])
        assert d.min() >= gap - 1e-9
        assert np.all(np.abs(s.people) <= 12.0 - 0.6 + 1e-9)


def _cells(points):
    r, c = GRID.world_to_cell(np.asarray(points, dtype=float))
    return list(zip(r.tolist(), c.tolist()))


def test_queue_label_is_a_u_closed_at_goal_open_at_tail():
    # goal at (0, 0.1), three people along +x at 1 m spacing (grid frame, robot elsewhere)
    s = Scene(np.array([[1.0, 0.1], [2.0, 0.1], [3.0, 0.1]]), np.array([0.0, 0.1]), (0, 1, 2))
    lab = label(s)
    hw, t = CFG.corridor_half_width, CFG.wall_thickness  # 0.45, 0.4
    row = GRID.world_to_cell(np.array([[0.0, 0.1]]))[0][0]
    # along the centre line: free from the goal past the tail
    assert not lab[
        row, GRID.world_to_cell(np.array([[x, 0.1] for x in np.arange(-0.3, 6, 0.2)]))[1]
    ].any()
    # walls beside every person: 0.6 m to the side is inside [hw, hw + t)
    for x in (0.0, 1.0, 2.0, 3.0):
        for y in (0.1 + 0.6, 0.1 - 0.6):
            (cell,) = _cells([[x + 0.01, y]])
            assert lab[cell] == 1.0, (x, y)
        (free,) = _cells([[x + 0.01, 0.1 + hw + t + 0.15]])
        assert lab[free] == 0.0
    # closed at the goal: wall 0.6 m before the goal on the axis
    (cap,) = _cells([[-0.61, 0.11]])
    assert lab[cap] == 1.0
    # open behind the tail: walls run tail_extension (0.8 m) past the last person, then stop
    (side_end,) = _cells([[3.0 + 0.7, 0.7]])
    (beyond,) = _cells([[3.0 + 1.1, 0.7]])
    assert lab[side_end] == 1.0 and lab[beyond] == 0.0


def test_group_label_fills_hull_and_gap():
    tri = np.array([[0.0, 3.0], [1.2, 3.0], [0.6, 4.0]])
    pair = np.array([[-4.0, -4.0], [-2.6, -4.0]])
    s = Scene(np.vstack([tri, pair, [[6.0, 6.0]]]), np.array([8.0, 8.0]), (), ((0, 1, 2), (3, 4)))
    lab = label(s)
    (centroid,) = _cells([tri.mean(0)])
    (gap,) = _cells([[-3.3, -4.0]])
    (outside,) = _cells([[0.6, 2.3]])  # 0.7 m below the triangle's base: beyond the 0.3 m margin
    (passer,) = _cells([[6.0, 6.0]])
    (goal,) = _cells([[8.0, 8.0]])
    assert lab[centroid] == 1 and lab[gap] == 1
    assert lab[outside] == 0 and lab[passer] == 0 and lab[goal] == 0


def test_empty_and_goal_only_scenes_have_empty_labels():
    assert not label(Scene.empty()).any()
    assert not label(Scene(np.array([[1.0, 1.0]]), np.array([3.0, 3.0]))).any()


def test_scene_validation():
    with pytest.raises(SceneError, match="needs a goal"):
        Scene(np.zeros((2, 2)), None, (0, 1))
    with pytest.raises(SceneError, match="out of range"):
        Scene(np.zeros((2, 2)), np.zeros(2), (0, 5))
    with pytest.raises(SceneError, match="unknown test set"):
        generate_test_set("crowd")


def test_test_set_sizes_are_the_papers():
    assert {k: v[1] for k, v in TEST_SETS.items()} == {"queue": 400, "groups": 300, "mixed": 300}


def test_labels_turn_with_the_scene():
    # the grid is symmetric about the robot, so a quarter turn of a scene turns its label exactly
    s = generate_test_set("mixed", n=1)[0]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    turned = Scene(s.people @ turn.T, s.goal @ turn.T, s.queue, s.groups)
    assert np.array_equal(label(s), np.rot90(label(turned), 1))
