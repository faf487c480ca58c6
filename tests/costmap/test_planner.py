import numpy as np
import pytest

from costmap.errors import GridError
from costmap.planner import NAVFN_COST_WEIGHT, PlannerConfig, plan


def _length(path):
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def test_free_grid_diagonal():
    path = plan(np.zeros((5, 5)), (0, 0), (4, 4))
    assert path.tolist() == [[i, i] for i in range(5)]


def test_wall_forces_detour_of_hand_computed_length():
    cost = np.zeros((5, 5))
    cost[0:4, 2] = 1.0  # wall in column 2, open only at row 4
    path = plan(cost, (0, 0), (0, 4))
    assert [4, 2] in path.tolist()
    assert _length(path) == pytest.approx(4 * np.sqrt(2) + 4)
    assert all(cost[r, c] < 0.5 for r, c in path)


def test_no_corner_cutting_between_two_blocked_cells():
    cost = np.zeros((3, 3))
    cost[0, 1] = cost[1, 0] = 1.0
    assert plan(cost, (0, 0), (1, 1)) is None
    cost[1, 0] = 0.0  # one side open: the diagonal step is allowed
    assert plan(cost, (0, 0), (1, 1)).tolist() == [[0, 0], [1, 1]]


def test_diagonal_wall_blocks():
    cost = np.zeros((6, 6))
    for i in range(6):
        cost[i, 5 - i] = 1.0  # one-cell-thick anti-diagonal wall
    assert plan(cost, (0, 0), (5, 5)) is None


def test_threshold_and_graded_costs():
    cost = np.zeros((3, 5))
    cost = np.zeros((5, 5))
    cost[2, 1:4] = 0.49  # below the threshold: passable but dear
    straight = plan(cost, (2, 0), (2, 4), cfg=PlannerConfig(cost_weight=0.0))
    assert straight.tolist() == [[2, c] for c in range(5)]
    avoided = plan(cost, (2, 0), (2, 4), cfg=PlannerConfig(cost_weight=5.0))
    assert not any(r == 2 and 1 <= c <= 3 for r, c in avoided)
    cost[2, 1:4] = 0.5  # at the threshold: an obstacle
    detour = plan(cost, (2, 0), (2, 4), cfg=PlannerConfig(cost_weight=0.0))
    assert len(detour) == 5 and all(cost[r, c] < 0.5 for r, c in detour)


def test_default_weight_is_navfn_and_decides_a_hand_computed_detour():
    # NavFn: a cell of Nav2 cost v costs 50 + 0.8·v, and the StaticLayer makes v = 254·c
    assert pytest.approx((50 + 0.8 * 254) / 50 - 1) == NAVFN_COST_WEIGHT
    assert PlannerConfig().cost_weight == NAVFN_COST_WEIGHT
    cost = np.zeros((5, 5))
    cost[2, 1:4] = 0.1
    # straight along row 2: 4 + 3·w·0.1; around through row 1 or 3: 2 + 2·√2 (free cells),
    # so the straight line wins for w·0.1 < (2·√2 − 2) / 3 = 0.276: w = 1 yes, NavFn's 4.064 no
    straight = plan(cost, (2, 0), (2, 4), cfg=PlannerConfig(cost_weight=1.0))
    assert straight.tolist() == [[2, c] for c in range(5)]
    around = plan(cost, (2, 0), (2, 4))
    assert _length(around) == pytest.approx(2 + 2 * np.sqrt(2))
    assert not any(r == 2 and 1 <= c <= 3 for r, c in around)


def test_people_cells_are_obstacles_and_blocked_ends():
    cost = np.zeros((5, 5))
    people = (np.array([0, 1, 2, 3, 4]), np.array([2, 2, 2, 2, 2]))
    assert plan(cost, (2, 0), (2, 4), people_cells=people) is None
    assert plan(cost, (2, 0), (2, 2), people_cells=(np.array([2]), np.array([2]))) is None
    cost[0, 0] = 1.0
    assert plan(cost, (0, 0), (4, 4)) is None


def test_bad_cells_raise():
    with pytest.raises(GridError, match="outside the 5×5 grid"):
        plan(np.zeros((5, 5)), (0, 0), (5, 0))
    with pytest.raises(GridError, match="square"):
        plan(np.zeros((5, 4)), (0, 0), (1, 1))


def test_obstacles_mask_blocks_like_a_wall():
    wall = np.zeros((5, 5), dtype=bool)
    wall[:, 2] = True
    assert plan(np.zeros((5, 5)), (2, 0), (2, 4), obstacles=wall) is None
    wall[4, 2] = False  # a gap at the bottom: the path goes through it
    path = plan(np.zeros((5, 5)), (2, 0), (2, 4), obstacles=wall)
    assert [4, 2] in path.tolist()
    with pytest.raises(GridError, match=r"obstacles: expected shape \(5, 5\)"):
        plan(np.zeros((5, 5)), (2, 0), (2, 4), obstacles=np.zeros((4, 4), dtype=bool))


def test_nearest_reachable_cell_when_the_goal_is_walled_off():
    # column 3 blocked: the goal (2, 4) is out of reach; the nearest reachable cell is (2, 2)
    # (distance 2; (1, 2) and (3, 2) are √5 away)
    wall = np.zeros((5, 5), dtype=bool)
    wall[:, 3] = True
    path = plan(np.zeros((5, 5)), (2, 0), (2, 4), obstacles=wall, nearest=True)
    assert path.tolist() == [[2, 0], [2, 1], [2, 2]]
    # a person on the goal: of the two cells next to it, (0, 1) and (1, 2), the cheaper to reach
    on_goal = (np.array([0]), np.array([2]))
    path = plan(np.zeros((3, 3)), (0, 0), (0, 2), on_goal, nearest=True)
    assert path.tolist() == [[0, 0], [0, 1]]
    assert plan(np.zeros((3, 3)), (0, 0), (0, 2), on_goal) is None
    # nothing reachable but the start: the start alone
    boxed = np.zeros((3, 3), dtype=bool)
    boxed[0, 1] = boxed[1, 0] = boxed[1, 1] = True
    alone = plan(np.zeros((3, 3)), (0, 0), (2, 2), obstacles=boxed, nearest=True)
    assert alone.tolist() == [[0, 0]]


def test_transient_obstacles_make_the_robot_wait_along_its_way():
    # a U open to the left: walls on rows 1 and 3 from column 2 on, closed at column 6; the goal
    # (2, 5) inside, a person at (2, 3) in the corridor. The Euclidean fallback stops beside
    # the goal outside the U (row 0 or 4, col 5: two cells away, the cell behind the person
    # three); with the person transient the robot waits in the corridor behind them: (2, 2),
    # where its way goes on.
    walls = np.zeros((5, 8), dtype=bool)
    walls[1, 2:7] = walls[3, 2:7] = True
    walls[2, 6] = True
    cost = np.zeros((8, 8))
    obstacles = np.zeros((8, 8), dtype=bool)
    obstacles[:5] = walls
    person = np.zeros((8, 8), dtype=bool)
    person[2, 3] = True
    blocked = obstacles | person
    beside = plan(cost, (2, 0), (2, 5), obstacles=blocked, nearest=True)
    assert beside[-1].tolist() in ([0, 5], [4, 5])
    behind = plan(cost, (2, 0), (2, 5), obstacles=blocked, nearest=True, transient=person)
    assert behind.tolist() == [[2, 0], [2, 1], [2, 2]]


def test_transient_fallback_with_no_way_on_takes_the_nearest_cell():
    # the goal (2, 4) walled in by non-transient obstacles: no cost to go anywhere, so the
    # straight-line distance decides, as without transient obstacles
    boxed = np.zeros((5, 5), dtype=bool)
    boxed[1:4, 3] = boxed[1, 4] = boxed[3, 4] = True
    person = np.zeros((5, 5), dtype=bool)
    person[0, 0] = True
    a = plan(np.zeros((5, 5)), (2, 0), (2, 4), obstacles=boxed | person, nearest=True)
    b = plan(
        np.zeros((5, 5)), (2, 0), (2, 4), obstacles=boxed | person, nearest=True, transient=person
    )
    assert a.tolist() == b.tolist()
    # (2, 2), (0, 4) and (4, 4) are all two cells from the goal: the cheapest to reach wins
    assert a.tolist() == [[2, 0], [2, 1], [2, 2]]
