import numpy as np
import pytest

from costmap.errors import SceneError
from costmap.generators import _reads_as_queue, generate_test_set, sample_scene, training_scene
from costmap.geometry import (
    convex_region,
    densify,
    inside_convex,
    path_enters_region,
    polyline_nearest,
    region_distance,
)
from costmap.grid import GRID
from costmap.scene_params import (
    MIXTURES,
    SET_GROUPS,
    TEST_SETS,
    GroupParams,
    QueueParams,
    SceneParams,
)
from costmap.scenes import LabelConfig, Scene, label, queue_polyline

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


def test_test_set_sizes_are_the_papers_then_ours():
    assert {k: v[1] for k, v in TEST_SETS.items()} == {
        "queue": 400,
        "groups": 300,
        "mixed": 300,
        **dict.fromkeys(SET_GROUPS["sparse"], 200),
        "curved": 200,
        "goal-groups": 200,
        "queue-groups": 200,
        "passers-by": 400,
    }
    assert SET_GROUPS["all"] == SET_GROUPS["paper"] + SET_GROUPS["all-limits"]
    assert set(SET_GROUPS["all"]) == set(TEST_SETS)


@pytest.mark.parametrize(
    ("name", "lo", "hi"),
    [("spacing-1.5-2.0", 1.5, 2.0), ("spacing-2.0-2.5", 2.0, 2.5), ("spacing-2.5-3.0", 2.5, 3.0)],
)
def test_sparse_sets_keep_their_spacing_along_the_axis(name, lo, hi):
    for s in generate_test_set(name, n=20):
        along, _ = _axis_frame(s)
        gaps = np.diff(along)
        # spacing drawn in [lo, hi] along the axis; the fitted axis and ±0.5 m deviation blur it
        assert np.all(gaps > lo - 0.6) and np.all(gaps < hi + 0.6)
        assert np.median(gaps) >= lo - 0.1
        assert len(s.queue) >= 2 and not s.groups


def test_curved_queue_people_lie_on_the_arc():
    # drift b = 2.5 m at 10 m: the arc tangent to +x at the goal with radius (100 + b²) / 2b
    qp = QueueParams(n_people=(5, 5), spacing=(2.0, 2.0), lateral=0.0, bend=(2.5, 2.5))
    s = sample_scene(np.random.default_rng(1), SceneParams(queue=qp, min_goal_distance=0.0))
    radius = (100.0 + 2.5**2) / 5.0
    rel = s.people[list(s.queue)] - s.goal
    arc = 2.0 * np.arange(1, 6)  # arc lengths of the five people
    chord = 2.0 * radius * np.sin(arc / (2.0 * radius))
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), chord, atol=1e-9)
    # the centre of the circle is equidistant (radius) from the goal and every person
    d = rel[0] / np.linalg.norm(rel[0])
    heading = np.arctan2(d[1], d[0]) - arc[0] / (2.0 * radius) * np.array([1.0, -1.0])
    for h in heading:  # the arc turns one way or the other
        t = np.array([np.cos(h), np.sin(h)])
        for side in (1.0, -1.0):
            c = side * radius * np.array([-t[1], t[0]])
            if np.allclose(np.linalg.norm(rel - c, axis=1), radius, atol=1e-6):
                return
    pytest.fail("people do not lie on one circle through the goal")


def test_pair_in_line_with_the_goal_reads_as_a_queue():
    goal = np.zeros(2)
    assert _reads_as_queue(goal, np.array([[0.5, 0.0], [1.5, 0.0]]))  # one behind the other
    assert _reads_as_queue(goal, np.array([[0.6, 0.3], [1.5, 0.9]]))  # 34° off the radial
    assert not _reads_as_queue(goal, np.array([[0.5, -0.6], [0.5, 0.6]]))  # side by side
    assert not _reads_as_queue(goal, np.array([[1.5, 0.0], [2.5, 0.0]]))  # 1.5 m away
    assert not _reads_as_queue(goal, np.array([[0.5, 0.0], [1.5, 0.0], [1.0, 1.0]]))  # a trio


def test_goal_groups_put_the_goal_beside_a_group_never_a_queue_of_two():
    for s in generate_test_set("goal-groups", n=40):
        hulls = [convex_region(s.people[list(g)]) for g in s.groups]
        d = [region_distance(s.goal[None], h)[0] for h in hulls]
        assert 0.45 - 1e-9 <= min(d) <= 1.0 + 1e-9
        assert not s.queue
        assert not any(_reads_as_queue(s.goal, s.people[list(g)]) for g in s.groups)


def test_queue_groups_stand_by_the_head_or_the_tail():
    ends = []
    for s in generate_test_set("queue-groups", n=40):
        hull = convex_region(s.people[list(s.groups[0])])
        head = region_distance(s.goal[None], hull)[0]
        tail = region_distance(s.people[s.queue[-1]][None], hull)[0]
        assert min(head, tail) <= 2.5 + 1e-9
        ends.append("head" if head <= 2.5 else "tail")
    assert {"head", "tail"} <= set(ends)


def test_passers_by_keep_clear_of_everyone_and_of_the_straight_path():
    for s in generate_test_set("passers-by", n=60):
        assert not s.queue and not s.groups and s.goal is not None
        pts = s.people
        if len(pts) > 1:
            gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 99
            assert gaps.min() >= 3.5
        if len(pts):
            assert np.linalg.norm(pts - s.goal, axis=1).min() >= 3.5
            d, _ = polyline_nearest(pts, np.vstack([np.zeros(2), s.goal]))
            assert d.min() >= 0.8


def test_labels_turn_with_the_scene():
    # the grid is symmetric about the robot, so a quarter turn of a scene turns its label exactly
    s = generate_test_set("mixed", n=1)[0]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    turned = Scene(s.people @ turn.T, s.goal @ turn.T, s.queue, s.groups)
    assert np.array_equal(label(s), np.rot90(label(turned), 1))


def _families(pred):
    return [p for _, p in MIXTURES["limits"] if pred(p)]


def test_limits_mixture_weights_are_percent():
    assert sum(w for w, _ in MIXTURES["limits"]) == pytest.approx(100.0)


def test_limits_pairs_stand_across_the_goal_line_and_never_as_a_queue_of_two():
    (params,) = _families(lambda p: p.groups is not None and p.groups.n_people == (2, 2))
    rng = np.random.default_rng(3)
    for _ in range(30):
        s = sample_scene(rng, params)
        assert not s.queue and s.groups and all(len(g) == 2 for g in s.groups)
        line = densify(np.vstack([np.zeros(2), s.goal]), 0.05)
        hulls = [convex_region(s.people[list(g)]) for g in s.groups]
        assert any(path_enters_region(line, h) for h in hulls)
        assert not any(_reads_as_queue(s.goal, s.people[list(g)]) for g in s.groups)


def test_limits_short_queues_have_a_small_group_by_the_head():
    (params,) = _families(lambda p: p.queue is not None and p.queue.n_people == (1, 4))
    rng = np.random.default_rng(4)
    for _ in range(30):
        s = sample_scene(rng, params)
        assert 1 <= len(s.queue) <= 4 and 1 <= len(s.groups) <= 3
        assert all(2 <= len(g) <= 3 for g in s.groups)
        hull = convex_region(s.people[list(s.groups[0])])
        assert region_distance(s.goal[None], hull)[0] <= 3.0 + 1e-9
