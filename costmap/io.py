"""Scene files: the ``socialnav costmap`` input lines and the stored test sets (JSON Lines).

Input line: ``{"people": [[x, y], ...], "goal": [x, y] | null}`` in metres in the grid frame
(robot at (0, 0), world axes). Test-set lines add ``"queue"`` (indices from the goal to the tail)
and ``"groups"`` (lists of member indices).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from costmap.errors import SceneError
from costmap.generators import generate_test_set
from costmap.grid import GRID, GridSpec
from costmap.scene_params import TEST_SETS
from costmap.scenes import Scene

__all__ = [
    "TEST_SET_DIR",
    "SceneInput",
    "load_test_set",
    "parse_scene_line",
    "read_scene_file",
    "read_test_set",
    "write_test_set",
]

#: The test sets generated from their fixed seeds, stored so evaluation need not regenerate them
#: (``python -m costmap.io`` rewrites them; a test checks they match the generator).
TEST_SET_DIR = Path(__file__).resolve().parent / "testsets"


@dataclass(frozen=True)
class SceneInput:
    """One validated input scene.

    Attributes:
        people: (n, 2) people inside the grid [m].
        goal: (2,) [m] or None (no queue can be recognised without a goal).
        dropped: people that were outside the grid and left out.
    """

    people: np.ndarray
    goal: np.ndarray | None
    dropped: int = 0


def _point(value: object, what: str) -> np.ndarray:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        msg = f"{what} must be a pair of numbers [x, y], got {json.dumps(value)}"
        raise SceneError(msg)
    if not all(math.isfinite(v) for v in value):
        msg = f"{what} must be finite, got {value}"
        raise SceneError(msg)
    return np.asarray(value, dtype=np.float64)


def parse_scene_line(text: str, spec: GridSpec = GRID) -> SceneInput:
    """Validate one input line; people outside the grid are dropped and counted.

    Raises:
        SceneError: invalid JSON, missing keys, wrong shapes, non-finite numbers, goal outside.
    """
    try:
        obj = json.loads(text)  # NaN/Infinity literals parse, and are rejected below
    except json.JSONDecodeError as err:
        msg = f"invalid JSON ({err.msg} at column {err.colno})"
        raise SceneError(msg) from err
    if not isinstance(obj, dict) or "people" not in obj:
        msg = 'expected an object with "people" (and "goal")'
        raise SceneError(msg)
    people_raw = obj["people"]
    if not isinstance(people_raw, list):
        msg = f'"people" must be a list of [x, y] pairs, got {type(people_raw).__name__}'
        raise SceneError(msg)
    people = np.array(
        [_point(p, f"person {i}") for i, p in enumerate(people_raw)], dtype=np.float64
    ).reshape(-1, 2)
    goal = None if obj.get("goal") is None else _point(obj["goal"], "goal")
    if goal is not None and not spec.contains(goal[None])[0]:
        half = spec.extent / 2.0
        msg = f"goal {goal.tolist()} is outside the grid (±{half:g} m around the robot)"
        raise SceneError(msg)
    inside = spec.contains(people)
    return SceneInput(people[inside], goal, int((~inside).sum()))


def read_scene_file(path: Path, spec: GridSpec = GRID) -> list[SceneInput]:
    """All scenes of a JSON Lines file (blank lines skipped).

    Raises:
        SceneError: naming the file and line of the first bad scene.
    """
    scenes = []
    with Path(path).open(encoding="utf-8") as f:
        for n, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                scenes.append(parse_scene_line(line, spec))
            except SceneError as err:
                msg = f"{path}:{n}: {err}"
                raise SceneError(msg) from err
    return scenes


def write_test_set(path: Path, scenes: list[Scene]) -> None:
    """Store scenes with their ground truth, one JSON object per line (rounded to 0.1 mm)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as f:
        for s in scenes:
            obj = {
                "people": np.round(s.people, 4).tolist(),
                "goal": None if s.goal is None else np.round(s.goal, 4).tolist(),
                "queue": list(s.queue),
                "groups": [list(g) for g in s.groups],
            }
            f.write(json.dumps(obj, separators=(",", ":")) + "\n")
    tmp.replace(path)


def read_test_set(path: Path) -> list[Scene]:
    """Scenes written by ``write_test_set``."""
    out = []
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            obj = json.loads(line)
            out.append(
                Scene(
                    np.asarray(obj["people"], dtype=np.float64).reshape(-1, 2),
                    None if obj["goal"] is None else np.asarray(obj["goal"], dtype=np.float64),
                    tuple(obj["queue"]),
                    tuple(tuple(g) for g in obj["groups"]),
                )
            )
    return out


def load_test_set(name: str, n: int | None = None, seed: int | None = None) -> list[Scene]:
    """Test set ``name``: the stored copy for its fixed seed, else generated.

    Args:
        name: queue, groups or mixed.
        n: the first n scenes (default: all of the paper's count).
        seed: another seed generates a new set of the same kind.
    """
    if name not in TEST_SETS:
        msg = f"unknown test set {name!r}; choose one of {', '.join(TEST_SETS)}"
        raise SceneError(msg)
    stored = TEST_SET_DIR / f"{name}.jsonl"
    if (seed is None or seed == TEST_SETS[name][2]) and stored.is_file():
        scenes = read_test_set(stored)
        return scenes if n is None else scenes[:n]
    return generate_test_set(name, n, seed)


if __name__ == "__main__":
    TEST_SET_DIR.mkdir(exist_ok=True)
    for set_name in TEST_SETS:
        write_test_set(TEST_SET_DIR / f"{set_name}.jsonl", generate_test_set(set_name))
        print(f"wrote {TEST_SET_DIR / set_name}.jsonl")
