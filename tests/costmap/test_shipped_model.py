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


def test_baseline_is_the_papers_recipe_on_the_same_data_and_budget(model):
    # the README's baseline column: the paper's network and recipe (plain BCE, Adam 1e-3, batch
    # 32), our data and loop, the shipped weights' wall-clock budget
    from ast import literal_eval

    ours = literal_eval(model.meta["config"])
    paper = load_model(DEFAULT_WEIGHTS.parent / "paper.safetensors")
    theirs = literal_eval(paper.meta["config"])
    assert paper.arch == "paper" and theirs["arch"] == "paper"
    assert (theirs["batch_size"], theirs["lr"]) == (32, 1e-3)
    assert (theirs["pos_weight"], theirs["goal_weight"], theirs["mouth_weight"]) == (1, 0, 0)
    for key in ("minutes", "mixture", "views", "precision", "seed", "workers"):
        assert theirs[key] == ours[key], key


# Golden floors on the first 100 scenes of each set, a few points under the shipped weights'
# scores there with the closed map (99 / 99 / 100 / 100 / 100 / 99 / 100 / 98 / 99 / 100):
# a regression guard, not the targets.
FLOORS = {
    "queue": 96.0,
    "groups": 97.0,
    "mixed": 97.0,
    "spacing-1.5-2.0": 97.0,
    "spacing-2.0-2.5": 97.0,
    "spacing-2.5-3.0": 97.0,
    "curved": 97.0,
    "goal-groups": 95.0,
    "queue-groups": 95.0,
    "passers-by": 98.0,
}


@pytest.mark.parametrize("name", list(FLOORS))
def test_shipped_weights_keep_their_success_on_100_scenes(model, name):
    scenes = load_test_set(name, n=100)
    costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
    result = evaluate_costs(costs, scenes, workers=2)
    assert result.success_rate >= FLOORS[name], result.failures()


def test_shipped_weights_beat_the_paper_on_its_three_sets(model):
    # the paper's three sets in full (400 / 300 / 300 scenes, as `socialnav eval`): the shipped
    # weights score 99.5 / 99.33 / 100 against the paper's 95.75 / 98.67 / 97.33; the project's
    # target of 99.5 on each is not met on groups yet (costmap/MODEL.md)
    from costmap.evaluate import PAPER_SUCCESS, run_evaluation

    results = run_evaluation(["queue", "groups", "mixed"], {"ours": model})
    for name, res in results.items():
        assert res["ours"].success_rate >= 98.5, (name, res["ours"].failures())
        assert res["ours"].success_rate > PAPER_SUCCESS[name]
        assert res["no social map"].success_rate < 10.0  # the criteria bite


def test_closing_is_what_lifts_the_queue_sets(model):
    # without the closing the same weights fail 8 scenes of these three sets, with it 4
    # (queue 3 → 2, queue-groups 5 → 2, mixed none either way; groups 2 either way)
    raw = load_model(closing=1)
    for name, n_raw, n_closed in (("queue", 3, 2), ("mixed", 0, 0), ("queue-groups", 5, 2)):
        scenes = load_test_set(name)
        pairs = [(s.people, s.goal) for s in scenes]
        fails = [
            sum(1 for r in evaluate_costs(m.predict_scenes(pairs), scenes, workers=2).reasons if r)
            for m in (raw, model)
        ]
        assert fails == [n_raw, n_closed], name


def test_costs_are_rotation_consistent(model):
    # the grid is symmetric about the robot: a quarter turn of the scene turns the map
    scene = load_test_set("mixed", n=1)[0]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    a = model.predict(scene.people, scene.goal)
    b = model.predict(scene.people @ turn.T, scene.goal @ turn.T)
    agree = np.mean((a >= 0.5) == (np.rot90(b, 1) >= 0.5))
    assert agree > 0.99


def test_every_demo_scene_follows_the_norms(model):
    # the hand-placed scenes of `make demo` (the mixed one's tail 2.2 m inside the grid's edge: an
    # entrance in the last metre can come out sealed, costmap/MODEL.md)
    from costmap.evaluate import check_path, plan_scene
    from socialnav.demo import DEMO_SCENES

    for key, (_, scene) in DEMO_SCENES.items():
        cost = model.predict(scene.people, scene.goal)
        assert check_path(plan_scene(cost, scene), scene) == "", key
