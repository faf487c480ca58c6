import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

import costmap.train
from costmap.grid import GRID, INPUT_CHANNELS
from costmap.model import load_model
from costmap.scenes import Scene
from costmap.train import (
    TrainConfig,
    _Batches,
    _dihedral,
    _lr_factor,
    loss_weight,
    make_batch,
    mouth_mask,
    train,
)

TINY = TrainConfig(samples=8 * 4, epochs=1, batch_size=8, workers=0, checkpoint_every=2, warmup=1)


def test_batches_are_deterministic_and_labelled():
    x1, y1, m1 = make_batch(5, 3, 8, 2)
    x2, y2, m2 = make_batch(5, 3, 8, 2)
    assert np.array_equal(x1, x2) and np.array_equal(y1, y2) and np.array_equal(m1, m2)
    assert x1.shape == (8, 6, 120, 120) and y1.shape == m1.shape == (8, 1, 120, 120)
    assert set(np.unique(y1)) <= {0.0, 1.0}
    assert not np.any((m1 > 0) & (y1 > 0))  # the entrance weight only marks free cells
    assert not np.array_equal(make_batch(5, 4, 8, 2)[0], x1)


def test_dihedral_views_are_the_eight_symmetries():
    a = np.arange(16.0).reshape(4, 4)
    views = {_dihedral(a, k).tobytes() for k in range(8)}
    assert len(views) == 8
    assert np.array_equal(_dihedral(a, 1), np.rot90(a))
    assert np.array_equal(_dihedral(a, 4), a[:, ::-1])


def test_resumed_training_equals_uninterrupted(tmp_path):
    torch.set_num_threads(1)
    full = tmp_path / "full.safetensors"
    train(TINY, full, progress=False)
    part = tmp_path / "part.safetensors"
    train(TINY, part, progress=False, stop_after=2)
    assert not part.exists() and (tmp_path / "part.safetensors.ckpt").is_file()
    train(TINY, part, progress=False, resume=True)
    a, b = load_file(str(full)), load_file(str(part))
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=1e-6)
    assert load_model(part).arch == "sunet"
    torch.set_num_threads(2)


def test_resume_refuses_other_config(tmp_path):
    out = tmp_path / "w.safetensors"
    train(TINY, out, progress=False, stop_after=2)
    with pytest.raises(ValueError, match="cannot resume"):
        train(TrainConfig(**{**TINY.__dict__, "lr": 1e-4}), out, progress=False, resume=True)
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(TINY, tmp_path / "other.safetensors", progress=False, resume=True)
    # a checkpoint from before budgets and processes were recorded resumes as a 1-process run
    ckpt = tmp_path / "w.safetensors.ckpt"
    state = torch.load(ckpt, weights_only=True)
    del state["world_size"], state["config"]["minutes"]
    torch.save(state, ckpt)
    assert train(TINY, out, progress=False, resume=True)["step"] == TINY.total_steps


def test_loss_weight_adds_the_weights_cell_by_cell():
    cfg = TrainConfig(pos_weight=1.5, goal_weight=2.0, mouth_weight=4.0)
    x = np.zeros((1, INPUT_CHANNELS, 2, 2), dtype=np.float32)
    x[0, -1] = [[0.05, 0.2], [0.5, 0.0]]  # the goal's wide Gaussian: > 0.1 at (0, 1) and (1, 0)
    x[0, 0] = 1.0  # other channels do not count
    y = np.array([[[[1.0, 0.0], [1.0, 0.0]]]], dtype=np.float32)
    mouth = np.array([[[[0.0, 0.0], [0.0, 1.0]]]], dtype=np.float32)
    w = loss_weight(cfg, x, y, mouth)
    assert w.dtype == torch.float32
    assert w[0, 0].tolist() == [[1.5, 3.0], [3.5, 5.0]]


def test_precision_is_checked_and_old_checkpoints_resume_as_float32(tmp_path):
    with pytest.raises(ValueError, match="precision must be one of bf16, fp32, got 'fp16'"):
        TrainConfig(precision="fp16")
    fp32 = TrainConfig(**{**TINY.__dict__, "precision": "fp32"})
    out = tmp_path / "w.safetensors"
    train(fp32, out, progress=False, stop_after=2)
    ckpt = tmp_path / "w.safetensors.ckpt"
    state = torch.load(ckpt, weights_only=True)
    del state["config"]["precision"]  # as written before the field existed
    torch.save(state, ckpt)
    with pytest.raises(ValueError, match="'precision': 'fp32'"):
        train(TINY, out, progress=False, resume=True)  # bf16, the default
    train(fp32, out, progress=False, resume=True)
    assert out.is_file()


def test_mouth_mask_surrounds_the_open_end_of_the_queue():
    # goal at the origin, queue along +x: people at 1, 2 m; the walls end 0.8 m past the tail
    scene = Scene(people=np.array([[1.0, 0.0], [2.0, 0.0]]), goal=np.zeros(2), queue=(0, 1))
    m = mouth_mask(scene, 0.5)
    pts = GRID.cell_to_world(*np.nonzero(m))
    assert np.all(np.linalg.norm(pts - [2.8, 0.0], axis=1) <= 0.5)
    assert m.sum() == pytest.approx(np.pi * 0.5**2 / 0.2**2, rel=0.25)
    assert not mouth_mask(Scene(people=np.array([[1.0, 0.0]]), goal=np.zeros(2)), 0.5).any()


def test_learning_rate_follows_the_steps_or_the_time_budget():
    cfg = TrainConfig(samples=1000, batch_size=10, epochs=1, warmup=10)  # 100 steps
    assert _lr_factor(cfg, 0, 0.0) == pytest.approx(0.1)
    assert _lr_factor(cfg, 9, 0.0) == pytest.approx(1.0)
    assert _lr_factor(cfg, 55, 1e6) == pytest.approx(0.51)  # half-way through the cosine
    assert _lr_factor(cfg, 100, 0.0) == pytest.approx(0.02)
    timed = TrainConfig(**{**cfg.__dict__, "minutes": 2.0})
    assert _lr_factor(timed, 9, 1e6) == pytest.approx(1.0)  # the warm-up is still in steps
    assert _lr_factor(timed, 10, 60.0) == pytest.approx(0.51)  # half the budget
    assert _lr_factor(timed, 10, 120.0) == _lr_factor(timed, 99, 1e6) == pytest.approx(0.02)
    with pytest.raises(ValueError, match="minutes must be positive"):
        TrainConfig(minutes=0.0)


def test_time_budget_stops_training_and_excludes_evaluation(tmp_path, monkeypatch):
    # a fake clock that advances 1 s per batch made and 100 s per evaluation
    now = [0.0]

    def timed_batch(*args, **kwargs):
        now[0] += 1.0
        return make_batch(*args, **kwargs)

    def evaluate(net):
        now[0] += 100.0
        return {"evals": 1.0}

    monkeypatch.setattr(costmap.train, "make_batch", timed_batch)
    torch.set_num_threads(1)
    cfg = TrainConfig(**{**TINY.__dict__, "samples": 16, "epochs": 3, "minutes": 3.5 / 60})
    out = tmp_path / "w.safetensors"
    metrics = train(cfg, out, progress=False, evaluate=evaluate, clock=lambda: now[0])
    torch.set_num_threads(2)
    # steps end at 1, 2 (epoch end: evaluation), 3, 4 s: the budget is spent at step 4 of 6
    assert metrics == {"loss": metrics["loss"], "step": 4.0, "train_s": 4.0, "evals": 1.0}
    assert now[0] == 204.0  # evaluated after steps 2 and 4
    model = load_model(out)
    assert model.meta["steps"] == "4" and model.meta["world_size"] == "1"
    assert torch.load(out.with_name(out.name + ".ckpt"), weights_only=True)["step"] == 4


# 2 processes of data-parallel training (gloo over loopback), each doing these runs in turn
_RUNS = ("full", "again", "part", "resumed", "cli-budget")


def _rank_main(spec_file: str) -> None:
    """One process of test_two_processes: runs ``_RUNS``, saving per run the weights this
    process holds and the batch indices it trained on."""
    import functools
    import json
    import os

    import costmap.train as T
    from socialnav.cli import main

    spec = json.loads(Path(spec_file).read_text())
    rank = int(os.environ["RANK"])
    seen, nets = [], []
    make, build, run_train = T.make_batch, T.build, T.train

    def recording_make_batch(seed, index, *args, **kwargs):
        seen.append(index)
        return make(seed, index, *args, **kwargs)

    def recording_build(arch):
        nets.append(build(arch))
        return nets[-1]

    T.make_batch, T.build = recording_make_batch, recording_build
    torch.set_num_threads(1)
    tiny = TrainConfig(**spec["tiny"])
    d = Path(spec["dir"])
    for name in _RUNS:
        os.environ["MASTER_PORT"] = _run_port(d / f"{name}.port", rank)
        seen.clear()
        out = d / f"{'part' if name in ('part', 'resumed') else name}.safetensors"
        if name == "cli-budget":
            if rank != 0:  # a clock that never moves: process 0's decides when to stop
                T.train = functools.partial(run_train, clock=lambda: 0.0)
            argv = ["train", "--out", str(out), "--samples", "32", "--batch-size", "8"]
            argv += ["--epochs", "1", "--workers", "0", "--threads", "1", "--device", "cpu"]
            assert main([*argv, "--minutes", "1e-9"]) == 0
        else:
            kw = {"stop_after": 2} if name == "part" else {"resume": name == "resumed"}
            T.train(tiny, out, progress=False, device="cpu", **kw)
        torch.save({"state": nets[-1].state_dict(), "seen": seen}, d / f"{name}.{rank}.pt")


def _run_port(file: Path, rank: int) -> str:
    """The rendezvous port of one run: process 0 picks a free one just before it binds it and
    writes it to ``file``; process 1 waits for the file. (Ports picked all at once in advance
    could be taken meanwhile, e.g. by gloo's own connections, and process 0 then failed.)"""
    import time

    if rank == 0:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = str(s.getsockname()[1])
        file.with_suffix(".tmp").write_text(port)
        file.with_suffix(".tmp").replace(file)
        return port
    while not file.exists():
        time.sleep(0.01)
    return file.read_text()


def _wait_all(procs: list[subprocess.Popen], timeout: float) -> None:
    """Waits until every process has ended, or one failed, or ``timeout`` seconds passed."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        codes = [p.poll() for p in procs]
        if all(c == 0 for c in codes) or any(c not in (None, 0) for c in codes):
            return
        time.sleep(0.1)


def test_two_processes_train_identically_reproducibly_and_resume(tmp_path):
    import json

    spec = {"tiny": TINY.__dict__, "dir": str(tmp_path)}
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(spec))
    procs = []
    for rank in range(2):
        env = {
            **os.environ,
            "RANK": str(rank),
            "LOCAL_RANK": str(rank),
            "WORLD_SIZE": "2",
            "MASTER_ADDR": "127.0.0.1",
            "GLOO_SOCKET_IFNAME": "lo",
            "OMP_NUM_THREADS": "1",
        }
        code = f"from tests.costmap.test_train import _rank_main; _rank_main({str(spec_file)!r})"
        with (tmp_path / f"log.{rank}").open("wb") as log:  # a file: a pipe could fill
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", code],
                    env=env,
                    cwd=Path(__file__).resolve().parents[2],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
    try:  # a process that fails ends the other (left alone, it would wait at the rendezvous)
        _wait_all(procs, timeout=600)
    finally:
        for p in procs:
            p.kill()
    logs = [(tmp_path / f"log.{rank}").read_text() for rank in range(2)]
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log
    got = {
        (name, rank): torch.load(tmp_path / f"{name}.{rank}.pt", weights_only=True)
        for name in _RUNS
        for rank in range(2)
    }

    def same(a, b):
        return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)

    for name in _RUNS:  # the processes end with identical weights
        assert same(got[name, 0]["state"], got[name, 1]["state"]), name
    # process r trains on global batches i·2 + r: its own data, decided by the seed
    assert got["full", 0]["seen"] == [0, 2, 4, 6] and got["full", 1]["seen"] == [1, 3, 5, 7]
    assert same(
        load_file(str(tmp_path / "full.safetensors")), got["full", 0]["state"]
    )  # process 0's file
    assert same(got["again", 0]["state"], got["full", 0]["state"])  # reproducible
    # interrupted after 2 steps and resumed: the same data and weights as uninterrupted
    assert got["resumed", 0]["seen"] == [4, 6] and got["resumed", 1]["seen"] == [5, 7]
    assert same(got["resumed", 0]["state"], got["full", 0]["state"])
    assert torch.load(tmp_path / "part.safetensors.ckpt", weights_only=True)["world_size"] == 2
    # the budget ran out at step 1 on process 0's clock, and process 1 stopped there too
    assert got["cli-budget", 0]["seen"] == [0] and got["cli-budget", 1]["seen"] == [1]
    budget = load_model(tmp_path / "cli-budget.safetensors")
    assert budget.meta["steps"] == "1" and budget.meta["world_size"] == "2"
    with pytest.raises(ValueError, match=r"written by a run of 2 process\(es\), this one has 1"):
        train(TINY, tmp_path / "part.safetensors", progress=False, resume=True)


def test_worker_batches_are_make_batch_in_shared_slots_channels_last():
    # two data workers of process 1 of 2: step i is global batch 2i + 1, made by worker i mod 2
    # into its ring of slots; each batch as make_batch and loss_weight make it, channels-last
    cfg = TrainConfig(**{**TINY.__dict__, "workers": 2, "views": 2})
    with _Batches(cfg, 3, 3 + 2 * _Batches.SLOTS + 1, rank=1, world=2) as batches:
        steps = list(range(batches.start, batches.stop))
        for i, (x, y, w) in zip(steps, batches, strict=True):
            ex, ey, em = make_batch(cfg.seed, 2 * i + 1, cfg.batch_size, cfg.views)
            assert x.is_contiguous(memory_format=torch.channels_last)
            assert np.array_equal(x.numpy(), ex) and np.array_equal(y.numpy(), ey)
            assert torch.equal(w, loss_weight(cfg, ex, ey, em))
        procs = [p for p, *_ in batches.workers]
    assert procs and not any(p.is_alive() for p in procs)  # leaving the block ends them


def test_a_failing_data_worker_raises_in_the_training_process(monkeypatch):
    def failing_batch(seed, index, *args, **kwargs):
        if index == 2:
            raise ValueError("no scene for batch 2")
        return make_batch(seed, index, *args, **kwargs)

    monkeypatch.setattr(costmap.train, "make_batch", failing_batch)  # the forked worker's too
    cfg = TrainConfig(**{**TINY.__dict__, "workers": 1})
    with _Batches(cfg, 0, 4) as batches, pytest.raises(RuntimeError) as info:
        for _ in batches:
            pass
    assert "the data worker failed making step 2" in str(info.value)
    assert "ValueError: no scene for batch 2" in str(info.value)  # the worker's traceback


def test_an_unknown_mixture_and_negative_workers_are_refused():
    with pytest.raises(ValueError, match="unknown mixture 'nope'; choose one of paper, limits"):
        TrainConfig(mixture="nope")
    with pytest.raises(ValueError, match=r"workers must be ≥ 0 .*, got -1"):
        TrainConfig(workers=-1)


def test_native_precision_is_bf16_only_where_bf16_units_are(monkeypatch):
    import hw
    from costmap.train import native_precision

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for flags, want in (("avx2 fma", "fp32"), ("avx2 fma avx512f avx512_bf16", "bf16")):
        info = hw.parse_cpuinfo(f"model name: X\nflags: {flags}\n", 2)
        monkeypatch.setattr(hw, "cpu_info", lambda info=info: info)
        assert native_precision() == want
        assert native_precision("cpu") == want
        assert native_precision("cuda") == "bf16"
    capped = hw.parse_cpuinfo(
        "model name: X\nflags: avx2 fma avx512f amx_tile amx_bf16\n", 2, "AVX2"
    )
    monkeypatch.setattr(hw, "cpu_info", lambda: capped)
    assert native_precision("cpu") == "fp32"  # oneDNN capped to AVX2 has no bf16 kernels
