"""A recording's outputs do not depend on how it is replayed; a re-run redoes only what is not
its own finished work; a worker that dies fails its recording alone."""

import json
import os
import shutil
import signal
import threading
import time

import pytest

from socialnav.cli import main
from socialnav.config import Config
from socialnav.replay.collection import LocalRunner, find_recordings, run_replays
from tests.bags.conftest import write_recording

CFG = Config(precision="fp32")  # the same detector on every CPU that runs this


def test_outputs_are_the_same_alone_in_a_folder_in_any_order_and_in_processes(
    tmp_path, collection, replay_outputs
):
    found = find_recordings([collection])
    names = [f.name for f in found]
    assert names == ["cut", "site/b.bag", "site/plain", "z"]
    alone = {}
    for f in found:
        run_replays(list(f.parts), tmp_path / "alone" / f.name, CFG, progress=False)
        alone[f.name] = replay_outputs(tmp_path / "alone" / f.name)
    tracked = sum(len(json.loads(x)["tracks"]) for x in alone["site/plain"][0].splitlines())
    assert tracked > 0  # people were seen: the detector's schedule matters
    assert alone["cut"] != alone["site/plain"]
    run_replays([collection], tmp_path / "folder", CFG, progress=False)
    backwards = [collection / n for n in reversed(names)]  # each under its own name
    run_replays(backwards, tmp_path / "backwards", CFG, progress=False)
    run_replays([collection], tmp_path / "jobs", CFG, jobs=2, progress=False)
    for f in found:
        own = f.parts[0].name
        assert replay_outputs(tmp_path / "folder" / f.name) == alone[f.name], f.name
        assert replay_outputs(tmp_path / "backwards" / own) == alone[f.name], f.name
        assert replay_outputs(tmp_path / "jobs" / f.name) == alone[f.name], f.name


def test_a_killed_worker_fails_its_recording_alone_and_a_rerun_redoes_only_it(
    tmp_path, collection, sprites
):
    from sampleworld.world import write_sample

    root = tmp_path / "recs"
    shutil.copytree(collection / "site", root)
    write_sample(root / "long", sprites, seed=3, duration=6.0, progress=False)
    out = tmp_path / "out"
    runner = LocalRunner(jobs=2)
    killed: list[int] = []

    def kill_mid_recording() -> None:
        stage = out / ".long.partial"  # the recording's outputs being written
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            pid = runner.pids.get("long")
            if pid is not None and (stage / "long" / "tracks.jsonl").is_file():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_mid_recording)
    killer.start()
    rows = run_replays([root], out, CFG, runner=runner, progress=False)
    killer.join()
    assert killed
    by = {r["recording"]: r for r in rows}
    assert by["long"]["status"] == "failed"
    assert by["long"]["error"] == "the worker process died (SIGKILL) while replaying it"
    assert by["b.bag"]["status"] == by["plain"]["status"] == "ok"
    assert not (out / "long").exists()  # nothing that looks finished
    again = run_replays([root], out, CFG, jobs=2, progress=False)
    assert {r["recording"]: r["status"] for r in again} == {
        "b.bag": "done before",
        "long": "ok",
        "plain": "done before",
    }


# --------------------------------------------------------------------------- what is done


@pytest.fixture
def quick(monkeypatch):
    """Replays without a real detector (the summaries, not the detections, are tested)."""
    import socialnav.runtime as runtime
    from tests.helpers import NoPeople

    monkeypatch.setattr(runtime, "make_detector", lambda *a, **k: NoPeople())


def test_a_summary_that_is_not_ours_is_one_line_and_left_alone(tmp_path, quick, capsys):
    bag = write_recording(tmp_path / "rec", "mcap", n=2)
    out = tmp_path / "o"
    out.mkdir()
    for text, why in (
        ("{}", "no frame counts"),
        ("[1, 2]", "no frame counts"),
        ('{"frames": {"processed": 1}', "Expecting"),  # cut short
    ):
        (out / "summary.json").write_text(text)
        assert main(["replay", str(bag), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        (line,) = err.splitlines()
        assert line.startswith(f"socialnav: error: {out / 'summary.json'} is not a socialnav")
        assert why in line and line.endswith("pass --force to replace it")
        assert (out / "summary.json").read_text() == text  # nothing overwritten
        assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert main(["replay", str(bag), "--out", str(out), "--force"]) == 0
    assert json.loads((out / "summary.json").read_text())["frames"]["processed"] == 2


def test_what_changed_is_redone_and_said(tmp_path, quick, capsys):
    from costmap.model import load_model, save_weights

    root = tmp_path / "recs"
    write_recording(root / "a", "mcap", n=2)
    write_recording(root / "b", "mcap", n=3)
    out = tmp_path / "out"
    cfg = Config()
    assert [r["status"] for r in run_replays([root], out, cfg, progress=False)] == ["ok"] * 2

    def again(c: Config) -> dict[str, str]:
        capsys.readouterr()
        rows = run_replays([root], out, c, progress=False)
        table = capsys.readouterr().out
        for r in rows:
            if "redone" in r:
                assert f"ok (redone: {r['redone']})" in table
        return {r["recording"]: r.get("redone", r["status"]) for r in rows}

    assert again(cfg) == {"a": "done before", "b": "done before"}
    # another version of a recording: its files' size or time differ
    mcap_file = next((root / "b").glob("*.mcap"))
    os.utime(mcap_file, ns=(mcap_file.stat().st_atime_ns, mcap_file.stat().st_mtime_ns + 10**9))
    assert again(cfg) == {"a": "done before", "b": "the recording changed"}
    # another model: the same network saved with other metadata (other bytes)
    model = load_model()
    weights = tmp_path / "retrained.safetensors"
    save_weights(model._net.net, model.arch, weights, {**model.meta, "note": "retrained"})
    changed = Config(model=str(weights))
    assert again(changed) == {"a": "the model changed", "b": "the model changed"}
    assert again(changed) == {"a": "done before", "b": "done before"}
    # another configuration that shapes the outputs, and one that does not
    assert again(Config(model=str(weights), conf=0.3)) == {
        "a": "the configuration changed",
        "b": "the configuration changed",
    }
    assert again(Config(model=str(weights), conf=0.3, threads=2)) == {
        "a": "done before",
        "b": "done before",
    }
    # a summary of an older socialnav, without provenance
    summary = json.loads((out / "a" / "summary.json").read_text())
    del summary["provenance"]
    (out / "a" / "summary.json").write_text(json.dumps(summary))
    assert again(Config(model=str(weights), conf=0.3)) == {
        "a": "written without a provenance (an older socialnav)",
        "b": "done before",
    }
    # one recording given alone says it too
    capsys.readouterr()
    assert main(["replay", str(root / "a"), "--out", str(tmp_path / "one")]) == 0
    os.utime(next((root / "a").glob("*.mcap")), ns=(0, 10**9))
    capsys.readouterr()
    assert main(["replay", str(root / "a"), "--out", str(tmp_path / "one")]) == 0
    assert "a: replayed again: the recording changed" in capsys.readouterr().out
