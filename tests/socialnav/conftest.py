"""Fixtures of the application's tests: recordings with people, and what a replay must repeat."""

import json
from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def collection(tmp_path_factory, sprites):
    """Sample-world recordings with people: ``site/plain`` and ``cut`` (its first 70 %), a ROS 1
    one and another world."""
    from sampleworld.world import write_sample

    root = tmp_path_factory.mktemp("collection")
    write_sample(root / "cut", sprites, seed=0, duration=1.4, progress=False)
    write_sample(root / "site" / "plain", sprites, seed=0, duration=2.0, progress=False)
    write_sample(root / "site" / "b.bag", sprites, seed=2, duration=2.0, ros1=True, progress=False)
    write_sample(root / "z", sprites, seed=1, duration=1.5, progress=False)
    return root


def _outputs(out: Path) -> tuple[bytes, list[tuple[str, int, bytes]], dict]:
    from mcap.reader import make_reader

    (mcap_file,) = (out / "bag").glob("*.mcap")
    with open(mcap_file, "rb") as f:
        msgs = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]
    summary = json.loads((out / "summary.json").read_text())
    for timing in ("seconds", "wall_seconds", "fps"):
        summary.pop(timing)
    return (out / "tracks.jsonl").read_bytes(), msgs, summary


@pytest.fixture(scope="session")
def replay_outputs() -> Callable[[Path], tuple[bytes, list[tuple[str, int, bytes]], dict]]:
    """What must be identical however a recording is replayed: its tracks.jsonl, the output
    bag's messages (topic, time, bytes) and the summary less its timings."""
    return _outputs
