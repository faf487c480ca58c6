"""The closed loop with the whole pipeline: rendered frames through YOLOv8, the floor, the tracker
and the network; the episode's recording replays to the maps the robot drove on."""

from __future__ import annotations

import numpy as np
import pytest

from socialnav.config import Config


@pytest.fixture(scope="module")
def runtime():
    from socialnav.runtime import load_runtime

    return load_runtime(Config(precision="fp32"), cpus=1)


def test_pipeline_episode_keeps_the_queue_and_replays_cell_for_cell(runtime, sprites, tmp_path):
    from sampleworld.world import read_ground_truth
    from socialnav.replay.recording import replay_recording
    from socialnav.simulate import run_pipeline_episode

    rec = tmp_path / "queue-back-3"
    ep, perception = run_pipeline_episode("queue-back", 3, runtime, sprites, rec)
    m = ep.metrics
    assert m.success, m.why
    assert not m.cut_in and m.collisions == 0
    frames = round(m.duration / 0.1)
    assert len(perception.results) == frames  # every rendered frame went through
    assert max(len(r.tracks) for r in perception.results) >= 2  # it saw the queue
    truth = read_ground_truth(rec)
    assert len(truth) == frames
    # the recording, replayed: the same tracks and the same maps as in the loop
    replayed = []
    replay_recording(
        [rec],
        tmp_path / "out",
        runtime.detector,
        runtime.model,
        Config(laser_people=True),  # as the simulation runs the pipeline (SIM_CONFIG)
        progress=False,
        sink=replayed.append,
    )
    assert len(replayed) == frames
    for loop, again in zip(perception.results, replayed):
        assert [(t.id, t.state) for t in loop.tracks] == [(t.id, t.state) for t in again.tracks]
        # the replay's TF buffer has the next frame's sample too: its interpolation at the
        # frame's own stamp may differ in the last bits
        assert np.allclose(
            np.array([t.xy for t in loop.tracks]).reshape(-1, 2),
            np.array([t.xy for t in again.tracks]).reshape(-1, 2),
            rtol=0,
            atol=1e-9,
        )
        assert np.array_equal(loop.costmap.cost, again.costmap.cost)


def test_pipeline_condition_needs_its_perception():
    from sim.episode import run_episode

    with pytest.raises(ValueError, match="'ours-pipeline' needs its perception"):
        run_episode("queue-back", 0, "ours-pipeline", model=object())
