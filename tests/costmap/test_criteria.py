import numpy as np

from costmap.evaluate import check_path, evaluate_costs
from costmap.io import load_test_set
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
