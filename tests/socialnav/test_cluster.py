"""``socialnav replay --ray`` on a real Ray cluster (``ray start --head``) in a private network."""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tests.bags.conftest import write_recording
from tests.middleware import (
    RAY_ENV,
    in_network_of,
    in_private_network,
    private_network_works,
    ray_head,
)

ray = pytest.importorskip("ray", reason="the cluster extra (pip install 'socialnav[cluster]')")

BIN = Path(sys.executable).parent
PORT = 6391


def _grids(out: Path) -> list[np.ndarray]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = (out / "bag").glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            np.asarray(m.data)
            for _, c, _, m in reader.iter_decoded_messages()
            if c.topic == "/social_costmap"
        ]


def _assert_same_outputs(a: Path, b: Path) -> None:
    assert (a / "tracks.jsonl").read_bytes() == (b / "tracks.jsonl").read_bytes()
    ga, gb = _grids(a), _grids(b)
    assert len(ga) == len(gb) > 0
    for x, y in zip(ga, gb):
        assert np.array_equal(x, y)


@pytest.fixture
def recordings(tmp_path):
    root = tmp_path / "recs"
    write_recording(root / "a", "mcap", n=4)
    (root / "site").mkdir()
    write_recording(root / "site" / "b.bag", "ros1", n=3)
    write_recording(root / "site" / "c", "sqlite3", n=5)
    return root


@pytest.fixture(scope="module")
def head():
    """A one-node Ray cluster (2 CPUs) on loopback in a network namespace of its own, shared by
    this module's tests (ending one takes 30 s)."""
    if not private_network_works():
        pytest.skip("no private network namespace (unshare -n) here")
    temp = Path(tempfile.mkdtemp(prefix="/tmp/sn-ray-"))  # Ray's socket paths must stay short
    try:
        with ray_head(PORT, temp) as proc:
            yield proc
    except RuntimeError as err:
        pytest.fail(str(err))
    finally:
        shutil.rmtree(temp, ignore_errors=True)


def _replay_on(head, args: list[str]) -> subprocess.CompletedProcess:
    """``socialnav replay ARGS --ray`` on the cluster of ``head``, in its network namespace."""
    cli = [str(BIN / "socialnav"), "replay", *args, "--ray", f"127.0.0.1:{PORT}"]
    return subprocess.run(
        in_network_of(head.pid, cli), capture_output=True, text=True, env=RAY_ENV, timeout=600
    )


def test_replay_on_a_ray_cluster_equals_a_local_run(tmp_path, recordings, head):
    from socialnav.replay.collection import run_replays

    bad = recordings / "site" / "broken.bag"
    bad.write_bytes(b"#ROSBAG V2.0\nno records")
    local = tmp_path / "local"
    rows = run_replays([recordings], local, progress=False)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "ok"]  # a, b.bag, broken, c

    out = tmp_path / "cluster"
    run = _replay_on(head, [str(recordings), "--out", str(out), "--jobs", "2"])
    said = run.stdout[-3000:] + run.stderr[-3000:]
    assert run.returncode == 2, said  # one recording failed
    assert "1 of 4 recordings failed" in run.stderr and "Traceback" not in run.stderr, said
    index = json.loads((out / "index.json").read_text())
    by = {r["recording"]: r for r in index}
    assert by["site/broken.bag"]["status"] == "failed" and by["site/broken.bag"]["error"]
    for name in ("a", "site/b.bag", "site/c"):
        assert by[name]["status"] == "ok" and by[name]["written_by"] == "worker"
        _assert_same_outputs(local / name, out / name)
    assert [by[r["recording"]].get("frames") for r in rows] == [r.get("frames") for r in rows]
    assert "site/broken.bag" in run.stdout and "failed:" in run.stdout


def test_actor_plan_gives_each_gpu_actor_one_gpu():
    from socialnav.replay.cluster import ClusterError, actor_plan

    cluster = {"CPU": 16.0, "GPU": 2.0}
    # CPU actors: one per `threads` CPUs, never more than the recordings or --jobs
    assert actor_plan(cluster, "cpu", 1, None, 40) == (16, 0, "cpu")
    assert actor_plan(cluster, "cpu", 3, None, 40) == (5, 0, "cpu")
    assert actor_plan(cluster, "cpu", 1, None, 3) == (3, 0, "cpu")
    assert actor_plan(cluster, "cpu", 1, 4, 40) == (4, 0, "cpu")
    # GPU actors: one GPU each, so at most one actor per GPU, each on the GPU Ray gave it
    assert actor_plan(cluster, "cuda", 1, None, 40) == (2, 1, "cuda")
    assert actor_plan(cluster, "cuda", 1, 8, 40) == (2, 1, "cuda")
    assert actor_plan(cluster, "cuda", 1, None, 1) == (1, 1, "cuda")
    assert actor_plan(cluster, "auto", 1, None, 40) == (2, 1, "cuda")
    assert actor_plan({"CPU": 2.0}, "auto", 1, None, 40) == (2, 0, "cpu")
    with pytest.raises(ClusterError, match="--device cuda: the Ray cluster has no GPUs"):
        actor_plan({"CPU": 2.0}, "cuda", 1, None, 40)
    with pytest.raises(ClusterError, match="--device cuda:1 names a GPU of one machine"):
        actor_plan(cluster, "cuda:1", 1, None, 40)


def test_gpu_replay_on_a_cluster_without_gpus_is_one_line(tmp_path, recordings, head):
    out = tmp_path / "o"
    run = _replay_on(head, [str(recordings / "a"), "--out", str(out), "--device", "cuda"])
    assert run.returncode == 2, run.stderr[-3000:]
    (line,) = [x for x in run.stderr.splitlines() if x.startswith("socialnav: error")]
    assert line.endswith(
        "--device cuda: the Ray cluster has no GPUs (ray status lists its resources)"
    )
    assert "Traceback" not in run.stderr and not out.exists()


def test_outputs_returned_to_the_driver_equal_a_local_run(tmp_path, recordings):
    # without shared storage an actor returns its outputs as an archive: the same code, no Ray
    from socialnav.config import Config
    from socialnav.replay.cluster import _Actor, _unpack
    from socialnav.replay.collection import Job, find_recordings, run_replays

    local = tmp_path / "local"
    run_replays([recordings], local, progress=False)
    actor = _Actor(Config(), threads=1)
    out = tmp_path / "driver"
    for found in find_recordings([recordings]):
        job = Job(found, out / found.rel, force=False, several=True)
        summary, archive = actor.replay_and_return(job)
        assert archive is not None and "error" not in summary
        _unpack(archive, job, None, summary)
        assert summary["output"] == str(out / found.rel)
        _assert_same_outputs(local / found.rel, out / found.rel)
    assert sorted(p.name for p in out.iterdir()) == ["a", "site"]  # no staging left behind


def test_ray_missing_or_no_cluster_is_one_line(tmp_path, recordings, monkeypatch, capsys):
    from socialnav.cli import main

    if not private_network_works():
        pytest.skip("no private network namespace (unshare -n) here")
    # no cluster at that address (inside a namespace of its own: nothing to find)
    cli = [str(BIN / "socialnav"), "replay", str(recordings / "a"), "--out", str(tmp_path / "o")]
    run = subprocess.run(
        in_private_network([*cli, "--ray", "127.0.0.1:6399"]),
        capture_output=True,
        text=True,
        timeout=300,
        env=RAY_ENV,
    )
    assert run.returncode == 2
    (line,) = [x for x in run.stderr.splitlines() if x.startswith("socialnav: error")]
    assert "--ray 127.0.0.1:6399: no Ray cluster there" in line and "ray start --head" in line
    assert not (tmp_path / "o").exists()
    # Ray not installed
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["replay", str(recordings / "a"), "--out", str(tmp_path / "o"), "--ray"]) == 2
    err = capsys.readouterr().err
    assert "--ray needs Ray, which is not installed: pip install 'socialnav[cluster]'" in err


# --------------------------------------------------------------------------- the same answer


def test_on_ray_with_any_number_of_actors_a_recording_gives_its_local_outputs(
    tmp_path, collection, replay_outputs, head
):
    from socialnav.config import Config
    from socialnav.replay.collection import find_recordings, run_replays

    found = find_recordings([collection])
    alone = {}
    for f in found:
        run_replays(list(f.parts), tmp_path / "alone" / f.name, Config(precision="fp32"))
        alone[f.name] = replay_outputs(tmp_path / "alone" / f.name)
    for actors in (1, 2):
        out = tmp_path / f"ray{actors}"
        args = [str(collection), "--out", str(out), "--jobs", str(actors), "--precision", "fp32"]
        run = _replay_on(head, args)
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        for f in found:
            assert replay_outputs(out / f.name) == alone[f.name], (actors, f.name)


def _actor_replaying() -> int | None:
    """The process id of a Ray actor replaying a recording now (Ray titles its processes)."""
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if cmd.startswith(b"ray::_Actor.replay_in_place"):
                return int(proc.name)
    return None


def test_a_killed_actor_fails_its_recording_alone_and_a_rerun_redoes_only_it(
    tmp_path, collection, sprites, head
):
    import os
    import signal
    import threading
    import time

    from sampleworld.world import write_sample

    root = tmp_path / "recs"
    shutil.copytree(collection / "site", root)
    write_sample(root / "long", sprites, seed=3, duration=6.0, progress=False)
    out = tmp_path / "out"
    killed: list[int] = []

    def kill_mid_recording() -> None:
        stage = out / ".long.partial" / "long" / "tracks.jsonl"  # being written
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not killed:
            pid = _actor_replaying()
            if pid is not None and stage.is_file():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            time.sleep(0.05)

    killer = threading.Thread(target=kill_mid_recording)
    killer.start()
    run = _replay_on(head, [str(root), "--out", str(out), "--jobs", "1"])  # one actor at a time
    killer.join()
    said = run.stdout[-3000:] + run.stderr[-3000:]
    assert killed and run.returncode == 2, said
    by = {r["recording"]: r for r in json.loads((out / "index.json").read_text())}
    assert by["long"]["status"] == "failed", said
    assert by["long"]["error"].startswith("its Ray actor died while replaying it"), said
    assert by["b.bag"]["status"] == by["plain"]["status"] == "ok"  # a fresh actor went on
    assert not (out / "long").exists()
    again = _replay_on(head, [str(root), "--out", str(out), "--jobs", "2"])
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    index = json.loads((out / "index.json").read_text())
    assert {r["recording"]: r["status"] for r in index} == {
        "b.bag": "done before",
        "long": "ok",
        "plain": "done before",
    }


def test_a_cluster_with_token_authentication_needs_the_token_and_says_so(tmp_path, recordings):
    if not private_network_works():
        pytest.skip("no private network namespace (unshare -n) here")
    temp = Path(tempfile.mkdtemp(prefix="/tmp/sn-ray-"))
    token = temp / "token"
    token.write_text("0123456789abcdef0123456789abcdef\n")  # `ray get-auth-token --generate`
    env = {**RAY_ENV, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    try:
        with ray_head(PORT + 1, temp, env=env) as proc:
            cli = [str(BIN / "socialnav"), "replay", str(recordings / "a"), "--ray"]
            cli.append(f"127.0.0.1:{PORT + 1}")
            for why, without in (
                ("this machine has no token", {"RAY_AUTH_TOKEN_PATH": str(temp / "none")}),
                ("authentication disabled here", {"RAY_AUTH_MODE": "disabled"}),
            ):
                run = subprocess.run(
                    in_network_of(proc.pid, [*cli, "--out", str(tmp_path / "no")]),
                    capture_output=True,
                    text=True,
                    env={**env, **without},
                    timeout=300,
                )
                assert run.returncode == 2, (why, run.stderr[-3000:])
                (line,) = [x for x in run.stderr.splitlines() if x.startswith("socialnav: error")]
                assert "the cluster refused this machine's authentication" in line, why
                assert "ray get-auth-token" in line and "RAY_AUTH_MODE=disabled" in line, why
                assert "Traceback" not in run.stderr and not (tmp_path / "no").exists()
            # the head's token here: it runs
            run = subprocess.run(
                in_network_of(proc.pid, [*cli, "--out", str(tmp_path / "yes")]),
                capture_output=True,
                text=True,
                env=env,
                timeout=600,
            )
            assert run.returncode == 0, run.stderr[-3000:]
            assert json.loads((tmp_path / "yes" / "summary.json").read_text())["frames"]["read"]
    except RuntimeError as err:
        pytest.fail(str(err))
    finally:
        shutil.rmtree(temp, ignore_errors=True)
