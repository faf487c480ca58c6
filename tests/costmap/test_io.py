import json

import numpy as np
import pytest

from costmap.errors import SceneError
from costmap.generators import generate_test_set
from costmap.io import (
    load_test_set,
    parse_scene_line,
    read_scene_file,
    read_test_set,
    write_test_set,
)
from costmap.scene_params import TEST_SETS


@pytest.mark.parametrize("name", list(TEST_SETS))
def test_stored_test_sets_match_the_generator(name):
    stored = load_test_set(name, n=12)
    fresh = generate_test_set(name, n=12)
    for a, b in zip(stored, fresh):
        np.testing.assert_allclose(a.people, b.people, atol=1e-4)
        np.testing.assert_allclose(a.goal, b.goal, atol=1e-4)
        assert a.queue == b.queue and a.groups == b.groups


def test_stored_sets_have_the_papers_sizes():
    assert [len(load_test_set(n)) for n in ("queue", "groups", "mixed")] == [400, 300, 300]


def test_test_set_round_trip(tmp_path):
    scenes = generate_test_set("mixed", n=3)
    write_test_set(tmp_path / "m.jsonl", scenes)
    back = read_test_set(tmp_path / "m.jsonl")
    assert [s.groups for s in back] == [s.groups for s in scenes]
    assert not list(tmp_path.glob("*.tmp"))


def test_parse_valid_line_drops_people_outside():
    s = parse_scene_line('{"people": [[1, 2], [30, 0], [-11.9, 11.9]], "goal": [3.5, -1]}')
    assert s.people.tolist() == [[1.0, 2.0], [-11.9, 11.9]] and s.dropped == 1
    assert s.goal.tolist() == [3.5, -1.0]
    assert parse_scene_line('{"people": [], "goal": null}').goal is None
    assert parse_scene_line('{"people": [[0, 1]]}').goal is None


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "invalid JSON"),
        ("[[1, 2]]", 'expected an object with "people"'),
        ('{"people": 3}', "must be a list"),
        ('{"people": [[1, 2, 3]]}', r"person 0 must be a pair of numbers"),
        ('{"people": [[1, "a"]]}', r"person 0 must be a pair"),
        ('{"people": [[NaN, 1]]}', "person 0 must be finite"),
        ('{"people": [], "goal": [1, Infinity]}', "goal must be finite"),
        ('{"people": [], "goal": [40, 0]}', "goal .* is outside the grid"),
    ],
)
def test_parse_rejects_bad_lines(line, message):
    with pytest.raises(SceneError, match=message):
        parse_scene_line(line)


def test_read_scene_file_names_the_line(tmp_path):
    f = tmp_path / "s.jsonl"
    f.write_text(json.dumps({"people": [[0, 1]], "goal": [2, 2]}) + "\n\n" + '{"people": [[1]]}\n')
    with pytest.raises(SceneError, match=r"s\.jsonl:3: person 0"):
        read_scene_file(f)
