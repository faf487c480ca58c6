"""Closed-loop episodes: the robot keeps the queue with our map and cuts in without one; the
metrics are reproducible from the seed; the set's table and files; the command's errors."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest

from sim.batch import episode_plan, run_set, summarise, table, write_set
from sim.episode import run_episode
from sim.world import IN_LINE


@pytest.fixture(scope="module")
def model():
    from costmap.model import load_model

    return load_model(threads=1)


def test_from_the_front_no_map_cuts_in_and_our_map_joins_at_the_end(model):
    none = run_episode("queue-front", 0, "none").metrics
    ours = run_episode("queue-front", 0, "ours-truth", model).metrics
    assert none.success and none.cut_in
    assert ours.success and not ours.cut_in
    assert ours.collisions == 0
    # joining at the end means waiting for those before it to be served
    assert ours.people_served > none.people_served
    assert ours.time_to_goal > none.time_to_goal


def test_own_perception_keeps_the_queue_and_repeats_exactly(model):
    a = run_episode("queue-side", 4, "ours-perception", model).metrics
    b = run_episode("queue-side", 4, "ours-perception", model).metrics
    assert asdict(a) == asdict(b)
    assert a.success and not a.cut_in and a.collisions == 0
    assert a.closest > 0.3  # never nearer than 0.3 m from its footprint to anyone's centre


def test_the_robot_waiting_near_the_counter_lets_the_served_person_finish(model):
    # the robot waits its turn 0.4 m from the service point; the person served before it is
    # done within 0.6 m of it (sim.world.SERVED; at 0.25 m it never got there: a timeout)
    m = run_episode("queue-side", 79, "ours-perception", model).metrics
    assert m.success and not m.cut_in and m.why == ""
    assert m.people_served == 5 and m.time_to_goal < 35  # a 2.6 s look back included


def test_looking_back_the_robot_lets_the_people_walking_up_behind_it_go_first(model):
    # queue-front 372: the head is called while the robot waits beside the line near the
    # counter, and the newcomers walk up behind it, out of its laser's and camera's view; it
    # cut in on them before it looked back (2026-12-24, v10)
    ep = run_episode("queue-front", 372, "ours-perception", model, record=True)
    assert ep.metrics.success and not ep.metrics.cut_in
    # the half turn: 27 steps standing, turning 0.12 rad each (W_MAX), after the first look around
    pose = np.array([s["robot"] for s in ep.steps if s["t"] > 11.0])
    turning = (np.abs(np.remainder(np.diff(pose[:, 2]) + math.pi, math.tau) - math.pi) > 0.119) & (
        np.linalg.norm(np.diff(pose[:, :2], axis=0), axis=1) == 0.0
    )
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], turning, [0]]))))[::2]
    assert runs.max() >= 26


def test_beside_the_line_the_robot_joins_the_way_up_before_it_walks_up_to_the_counter(model):
    # queue-side 349: the line empty, the robot waits 2.1 m beside it, 3.3 m up it, while
    # newcomers walk in; it cut across to the counter's side and came into line 0.2 m from the
    # service point, after two of them had taken their places 7.5 and 10.5 m back (v12)
    ep = run_episode("queue-side", 349, "ours-perception", model, record=True)
    assert ep.metrics.success and not ep.metrics.cut_in
    q = ep.world.queue
    xy = np.array([s["robot"][:2] for s in ep.steps]) - ep.world.goal
    off = np.abs(xy[:, 0] * q.approach[1] - xy[:, 1] * q.approach[0])
    first = int(np.flatnonzero(off >= IN_LINE)[-1]) + 1  # in line from here on
    assert float(xy[first] @ q.approach) > 1.5  # 1.8 m up its way, come 45° across


def test_recorded_episode_has_its_steps_and_maps(model):
    ep = run_episode("queue-back", 1, "ours-perception", model, record=True)
    steps = ep.steps
    assert len(steps) == round(ep.metrics.duration / 0.1)
    assert all("tracks" in s for s in steps)
    assert sum("cost" in s for s in steps) == (len(steps) + 1) // 2  # a map every 0.2 s
    assert steps[-1]["robot"][:2] == pytest.approx(ep.world.goal, abs=0.35)


def test_bad_condition_and_missing_model():
    with pytest.raises(ValueError, match="unknown condition 'ours'; choose from none"):
        run_episode("queue-front", 0, "ours")
    with pytest.raises(ValueError, match="needs the social cost model"):
        run_episode("queue-front", 0, "ours-truth")


def test_set_order_seeds_and_summary(tmp_path):
    assert episode_plan(3, ("groups", "corridor"), seed=10) == [
        ("groups", 10),
        ("corridor", 11),
        ("groups", 12),
    ]
    rows = run_set(2, scenarios=("queue-front",), conditions=("none",), jobs=1, progress=False)
    assert [(r["scenario"], r["seed"], r["condition"]) for r in rows] == [
        ("queue-front", 0, "none"),
        ("queue-front", 1, "none"),
    ]
    assert rows[0] == asdict(run_episode("queue-front", 0, "none").metrics)
    write_set(rows, tmp_path, {"seed": 0})
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(x) for x in lines] == rows
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["by condition"]["none"]["episodes"] == 2
    assert not list(tmp_path.glob(".*partial"))


def test_summary_of_hand_made_rows():
    def row(ok, cut, grp, col, close, near, t):
        return {
            "condition": "x",
            "scenario": "s",
            "success": ok,
            "cut_in": cut,
            "group_intrusion": grp,
            "collisions": col,
            "closest": close,
            "near_time": near,
            "time_to_goal": t,
        }

    rows = [
        row(True, False, False, 0, 0.5, 0.0, 10.0),
        row(True, True, False, 0, 0.7, 1.0, 20.0),
        row(False, False, True, 2, 0.1, 3.0, None),
        row(True, False, False, 0, 0.9, 0.0, 40.0),
    ]
    s = summarise(rows)["x"]
    assert s["success %"] == 75.0
    assert s["cut-in %"] == 25.0
    assert s["group intrusion %"] == 25.0
    assert s["cut-in or intrusion %"] == 50.0
    assert (s["collisions"], s["episodes with a collision"]) == (2, 1)
    assert s["closest approach min / median [m]"] == [0.1, 0.6]
    assert s["within 0.45 m, mean [s]"] == 1.0
    assert s["time to goal, median [s]"] == 20.0
    assert table({"x": s}).splitlines()[2].startswith("| x | 4 | 75.0 | 25.0 |")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--conditions", "none,ours"], "--conditions: unknown ours; choose from all, none,"),
        (["--scenarios", "lobby"], "--scenarios: unknown lobby; choose from all, queue-front"),
        (["--gif", "queue-front"], "--gif takes SCENARIO:SEED"),
        (["--gif", "all:0"], "--gif takes SCENARIO:SEED"),
        (["--seed", "-1"], "--seed must be ≥ 0, got -1"),
        (["--model", "nowhere.safetensors"], "nowhere.safetensors"),
        (["--episodes", "0"], "--episodes must be positive"),
        (["--out", "{tmp}/a file"], "--out must name a folder, got the file {tmp}/a file"),
    ],
)
def test_command_refuses_bad_input_in_one_line(args, message, tmp_path):
    (tmp_path / "a file").write_text("not a folder")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    message = message.replace("{tmp}", str(tmp_path))
    r = subprocess.run(
        [sys.executable, "-m", "socialnav", "sim", "--out", str(tmp_path), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["a file"]


def test_command_keeps_an_earlier_set_unless_forced(tmp_path):
    def sim(*extra, before=()):
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "socialnav",
                *before,
                "sim",
                "--episodes",
                "1",
                "--scenarios",
                "corridor",
                "--conditions",
                "none",
                "--jobs",
                "1",
                "--out",
                str(tmp_path),
                *extra,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )

    first = sim()
    assert first.returncode == 0
    from hw import cpu_info

    # the time of a set, with the CPU it ran on
    cpu = cpu_info().describe()
    assert json.loads((tmp_path / "summary.json").read_text())["cpu"] == cpu
    assert re.fullmatch(
        rf"1 episodes in \d+ s \({re.escape(cpu)}\); .*", first.stdout.splitlines()[-1]
    )
    rows = (tmp_path / "episodes.jsonl").read_bytes()
    again = sim("--seed", "7")
    assert again.returncode == 2
    assert again.stderr.strip() == (
        f"socialnav: error: {tmp_path / 'summary.json'} holds an earlier set of episodes "
        "(socialnav sim --episodes 1 --scenarios corridor --conditions none --jobs 1 --out "
        f"{tmp_path}); pass --force to replace it, or choose another --out"
    )
    assert (tmp_path / "episodes.jsonl").read_bytes() == rows
    # the command as it was typed, options before the subcommand too (-q once came out as
    # "socialnav sim sim ...")
    assert sim("--seed", "7", "--force", before=("-q",)).returncode == 0
    (row,) = map(json.loads, (tmp_path / "episodes.jsonl").read_text().splitlines())
    assert row["seed"] == 7
    assert json.loads((tmp_path / "summary.json").read_text())["command"] == (
        "socialnav -q sim --episodes 1 --scenarios corridor --conditions none --jobs 1 --out "
        f"{tmp_path} --seed 7 --force"
    )


def test_gif_of_one_episode_under_two_conditions(tmp_path):
    from PIL import Image

    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "socialnav",
            "sim",
            "--gif",
            "queue-front:0",
            "--conditions",
            "none,ours-truth",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "none: success True, cut-in True" in r.stdout
    assert "ours-truth: success True, cut-in False" in r.stdout
    gif = Image.open(tmp_path / "queue-front-0.gif")
    longest = max(
        run_episode("queue-front", 0, c, _model_or_none(c)).metrics.duration
        for c in ("none", "ours-truth")
    )
    assert gif.n_frames == -(-round(longest / 0.1) // 2)  # a frame every other step
    assert gif.size[0] > 2 * gif.size[1]  # two panels side by side


def _model_or_none(condition):
    if condition == "none":
        return None
    from costmap.model import load_model

    return load_model(threads=1)
