import numpy as np
import pytest

from costmap.evaluate import check_path, check_straight_line, evaluate_costs
from costmap.grid import GRID
from costmap.io import load_test_set
from costmap.scene_params import TEST_SETS
from costmap.scenes import Scene, label

QUEUE = Scene(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), np.array([0.0, 0.0]), (0, 1, 2))
PAIR = Scene(np.array([[0.0, 2.0], [0.0, 4.0]]), np.array([5.0, 3.0]), (), ((0, 1),))
TRIO = Scene(
    np.array([[0.0, 2.0], [1.0, 4.0], [-1.0, 4.0]]), np.array([0.0, 8.0]), (), ((0, 1, 2),)
)


def _p(*pts):
    return np.array(pts, dtype=float)


def test_joining_at_the_tail_passes():
    path = _p((6, 3), (5, 0), (4, 0), (2.5, 0.4), (1.5, -0.4), (0.5, 0.3), (0, 0))
    assert check_path(path, QUEUE) == ""


def test_cutting_between_two_people_fails():
    assert check_path(_p((1.5, 3), (1.5, 0.3), (0.5, 0.3), (0, 0)), QUEUE) == "cuts into the queue"


def test_cutting_between_first_person_and_goal_fails():
    assert check_path(_p((0.5, -4), (0.5, -0.3), (0, 0)), QUEUE) == "cuts into the queue"


def test_approaching_the_goal_from_the_front_fails():
    assert check_path(_p((-3, 0), (0, 0)), QUEUE) == "cuts into the queue"


def test_joining_then_leaving_the_line_fails():
    path = _p((6, 0), (3.5, 0), (2.5, 0.3), (2.5, 2.0), (0.5, 2.0), (0, 0))
    assert check_path(path, QUEUE) == "leaves the queue"


def test_no_path_fails():
    assert check_path(None, QUEUE) == "no path"


def test_crossing_between_two_group_members_fails():
    assert check_path(_p((-2, 3), (5, 3)), PAIR) == "crosses a group"
    assert check_path(_p((-2, 3), (-2, 5), (5, 5), (5, 3)), PAIR) == ""


def test_entering_a_group_hull_fails():
    assert check_path(_p((0, 0), (0, 8)), TRIO) == "crosses a group"
    assert check_path(_p((0, 0), (2, 3), (2, 6), (0, 8)), TRIO) == ""


def test_ground_truth_labels_pass_and_no_social_map_fails_on_queues():
    scenes = load_test_set("queue", n=60)
    labels = np.stack([label(s) for s in scenes])
    assert evaluate_costs(labels, scenes).success_rate == 100.0
    none = evaluate_costs(np.zeros_like(labels), scenes).success_rate
    assert none < 10.0


@pytest.mark.parametrize("name", [n for n in TEST_SETS if n not in ("queue", "groups", "mixed")])
def test_ground_truth_labels_pass_every_set_past_the_papers_limits(name):
    scenes = load_test_set(name, n=40)
    labels = np.stack([label(s) for s in scenes])
    assert evaluate_costs(labels, scenes).success_rate == 100.0
    if name.startswith("spacing") or name == "curved":
        assert evaluate_costs(np.zeros_like(labels), scenes).success_rate < 10.0


def test_a_goal_alone_needs_a_straight_line_free_of_social_obstacles():
    scene = Scene(np.array([[-3.0, 2.0]]), np.array([4.0, 0.1]))
    cost = np.zeros((GRID.size, GRID.size), dtype=np.float32)
    r, c = GRID.world_to_cell(np.array([[-3.0, 2.0]]))
    cost[r[0], c[0]] = 1.0  # on the passer-by, off the line: allowed
    assert check_straight_line(cost, scene) == ""
    assert evaluate_costs(cost[None], [scene]).reasons == ("",)
    r, c = GRID.world_to_cell(np.array([[2.0, 0.05]]))
    cost[r[0], c[0]] = 0.5  # the planner's threshold, on the line
    assert check_straight_line(cost, scene) == "social obstacle on the straight path"
    cost[r[0], c[0]] = 0.49
    assert check_straight_line(cost, scene) == ""
