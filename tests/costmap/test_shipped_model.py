"""Golden-metric checks of the shipped weights (marked slow; CI runs them)."""

import numpy as np
import pytest

from costmap.evaluate import evaluate_costs
from costmap.io import load_test_set
from costmap.model import DEFAULT_WEIGHTS, load_model

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_shipped_weights_are_the_default_and_documented(model):
    assert DEFAULT_WEIGHTS.is_file()
    assert model.arch == "sunet"
    assert model.meta["command"].startswith("socialnav train --out costmap/weights/sunet")
    assert "'seed': 0" in model.meta["config"]


# Golden floors on the first 100 scenes of each set: the shipped weights score 99 / 100 / 100
# there (the check after their last epoch, costmap/MODEL.md); the issue asks for at least 97 %.
FLOORS = {"queue": 97.0, "groups": 97.0, "mixed": 97.0}


@pytest.mark.parametrize("name", ["queue", "groups", "mixed"])
def test_shipped_weights_keep_their_success_on_100_scenes(model, name):
    scenes = load_test_set(name, n=100)
    costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
    result = evaluate_costs(costs, scenes, workers=2)
    assert result.success_rate >= FLOORS[name], result.failures()


def test_shipped_weights_meet_the_target_on_the_full_test_sets(model):
    # the paper's three sets in full (400 / 300 / 300 scenes, as `socialnav eval`): the project's
    # target is 99 % on each; the shipped weights score 99.75 / 100 / 99.67
    from costmap.evaluate import run_evaluation

    results = run_evaluation(["queue", "groups", "mixed"], {"ours": model})
    for name, res in results.items():
        assert res["ours"].success_rate >= 99.0, (name, res["ours"].failures())
        assert res["no social map"].success_rate < 10.0  # the criteria bite


def test_costs_are_rotation_consistent(model):
    # the grid is symmetric about the robot: a quarter turn of the scene turns the map
    scene = load_test_set("mixed", n=1)[0]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    a = model.predict(scene.people, scene.goal)
    b = model.predict(scene.people @ turn.T, scene.goal @ turn.T)
    agree = np.mean((a >= 0.5) == (np.rot90(b, 1) >= 0.5))
    assert agree > 0.99
