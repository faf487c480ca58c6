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
    assert model.meta["command"].startswith("socialnav train ")
    assert "'seed': 0" in model.meta["config"]


@pytest.mark.parametrize("name", ["queue", "groups", "mixed"])
def test_shipped_weights_reach_97_percent_on_100_scenes(model, name):
    scenes = load_test_set(name, n=100)
    costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
    result = evaluate_costs(costs, scenes, workers=2)
    assert result.success_rate >= 97.0, result.failures()


def test_costs_are_rotation_consistent(model):
    # the grid is symmetric about the robot: a quarter turn of the scene turns the map
    scene = load_test_set("mixed", n=1)[0]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    a = model.predict(scene.people, scene.goal)
    b = model.predict(scene.people @ turn.T, scene.goal @ turn.T)
    agree = np.mean((a >= 0.5) == (np.rot90(b, 1) >= 0.5))
    assert agree > 0.99
