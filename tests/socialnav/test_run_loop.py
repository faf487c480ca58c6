"""The threaded run loop gives the outputs of the sequential one: concurrent detection keeps the
detector's schedule by frame index, frames stay in order, errors reach the caller, and a replay
does not depend on what the same detector replayed before."""

from __future__ import annotations

import json
import random
import threading
import time

import numpy as np
import pytest

from costmap.model import load_model
from perception.backends import AlternatingDetector
from perception.detector import Detections
from perception.localize import LocalizeConfig
from socialnav.config import Config
from socialnav.pipeline import FrameProcessor, run_frames
from socialnav.replay.recording import replay_recording
from tests.bags.conftest import write_recording


class Slow:
    """A box whose score says which detector and which call made it; sleeps at random, so
    concurrent calls finish out of order."""

    concurrent = True
    streams = 2

    def __init__(self, score: float) -> None:
        self.score, self.calls, self.lock = score, 0, threading.Lock()
        self.threads: set[str] = set()

    def detect(self, rgb):
        with self.lock:
            self.calls += 1
            self.threads.add(threading.current_thread().name)
        time.sleep(random.uniform(0.0, 0.02))
        h, w = rgb.shape[:2]
        return Detections(np.array([[0.0, 0.0, w, h]]), np.array([self.score]))


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_alternating_schedule_follows_the_index_not_the_call_order():
    full, fast = Slow(0.5), Slow(0.25)
    both = AlternatingDetector(full, fast, every=3)
    img = np.zeros((6, 8, 3), np.uint8)
    scores = [float(both.detect_at(img, k).scores[0]) for k in (5, 0, 3, 4, 6)]
    assert scores == [0.25, 0.5, 0.5, 0.25, 0.5]
    assert both.detect_at(img, 1).reach == 6.0  # a fast pass reaches 6 m
    assert both.concurrent and both.streams == 2


def test_concurrent_detection_gives_the_sequential_outputs_in_order(tmp_path, model):
    random.seed(0)
    bag = write_recording(tmp_path / "rec", "mcap", n=12)
    cfg = Config(localize=LocalizeConfig(min_valid=4))

    def run(concurrent: bool) -> tuple[list, set[str]]:
        full, fast = Slow(0.5), Slow(0.25)
        # the whole image at full size: the stubs' boxes fill it (on the far rows they would be
        # cut by the band's edges and left out; tests/perception/test_band.py)
        both = AlternatingDetector(full, fast, every=3, band=False)
        both.concurrent = concurrent
        seen: list = []
        out = tmp_path / f"out-{concurrent}"
        replay_recording([bag], out, both, model, cfg, progress=False, sink=seen.append)
        lines = (out / "tracks.jsonl").read_text().splitlines()
        return [(r.frame.rgbd.stamp_ns, float(r.detections.scores[0])) for r in seen], {
            "lines": lines,
            "threads": full.threads | fast.threads,
        }

    seq, a = run(False)
    par, b = run(True)
    assert [s for s, _ in seq] == sorted(s for s, _ in seq)  # in order
    assert seq == par  # the same frames, the same size on each (full on 0, 3, 6, 9)
    assert [score for _, score in seq] == [0.5, 0.25, 0.25] * 4
    assert a["lines"] == b["lines"]
    assert len(b["threads"]) == 2  # two frames were detected at once


def test_an_error_in_the_detector_reaches_the_caller_and_stops_the_threads(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)

    class Broken:
        calls = 0

        def detect(self, rgb):
            self.calls += 1
            if self.calls == 3:
                raise RuntimeError("detector broke on the third frame")
            return Detections.empty()

    before = threading.active_count()
    with pytest.raises(RuntimeError, match="third frame"):
        replay_recording([bag], tmp_path / "out", Broken(), model, progress=False)
    assert not (tmp_path / "out").exists()  # nothing that looks complete
    assert threading.active_count() == before


def test_an_error_in_a_background_sink_reaches_the_caller(tmp_path, model):
    bag = write_recording(tmp_path / "rec", "mcap", n=6)
    calls = []

    def sink(r):
        calls.append(r)
        if len(calls) == 2:
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        replay_recording([bag], tmp_path / "out", Slow(0.5), model, progress=False, sink=sink)


def test_max_frames_and_halt_stop_the_loop(tmp_path, model):
    from bags.reader import Recording

    bag = write_recording(tmp_path / "rec", "mcap", n=10)
    cfg = Config(localize=LocalizeConfig(min_valid=4))
    for max_frames in (1, 4):
        proc = FrameProcessor(Slow(0.5), model, cfg, quiet=True)
        seen: list = []
        halt = threading.Event()
        with Recording([bag]) as rec:
            run_frames(rec, proc, [seen.append], max_frames=max_frames, halt=halt)
        assert len(seen) == max_frames == proc.counts["processed"]
        assert halt.is_set()


def test_a_replay_does_not_depend_on_what_the_detector_replayed_before(sample_bag, tmp_path):
    """The detector's schedule of image sizes restarts with each recording: a worker that
    replayed another recording (stopped at an odd frame) gives a fresh one's outputs."""
    from socialnav.runtime import load_runtime

    rt = load_runtime(Config(precision="fp32"))
    first = tmp_path / "first"
    replay_recording([sample_bag], first, rt.detector, rt.model, progress=False, max_frames=24)
    replay_recording(
        [sample_bag], tmp_path / "cut", rt.detector, rt.model, progress=False, max_frames=7
    )
    again = tmp_path / "again"
    replay_recording([sample_bag], again, rt.detector, rt.model, progress=False, max_frames=24)
    a = (first / "tracks.jsonl").read_text()
    assert a == (again / "tracks.jsonl").read_text()
    assert sum(len(json.loads(x)["tracks"]) for x in a.splitlines()) > 0
