"""Tracking on the sample recording against its ground truth, and the tracker's update time.

    .venv/bin/python scripts/bench_tracking.py [--bag DIR] [--replay DIR]

Replays the sample recording (or reads an existing replay's ``tracks.jsonl``) and reports:
id switches and lost tracks of the scripted people, the RMSE of confirmed tracks, the hidden
queued person through their occlusion, when the lidar removed the memory of the group member who
walked away (against the first scan that saw their spot free), and the update time with 20 people.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from bags.reader import Recording
from calib.records import PersonObservation
from sampleworld.world import SampleWorld, read_ground_truth
from tracking.clearing import ClearingConfig, view_spots
from tracking.tracker import Tracker

MATCH = 0.6  # a track within this distance of a person stands for them [m]


def load_tracks(path: Path) -> dict[int, list[dict]]:
    out = {}
    with open(path) as f:
        for line in f:
            rec = json.loads(line)
            out[rec["stamp_ns"]] = rec["tracks"]
    return out


def match(gt: np.ndarray, tracks: list[dict]) -> dict[int, dict]:
    """Person index → the track assigned to them (Hungarian, within MATCH)."""
    live = [t for t in tracks if t["state"] != "tentative"]
    if not live:
        return {}
    xy = np.array([[t["x"], t["y"]] for t in live])
    d = np.linalg.norm(gt[:, None] - xy[None], axis=2)
    r, c = linear_sum_assignment(np.where(d <= MATCH, d, 1e6))
    return {int(i): live[j] for i, j in zip(r, c) if d[i, j] <= MATCH}


def evaluate(bag: Path, tracks_file: Path, world: SampleWorld) -> dict[str, object]:
    truth = read_ground_truth(bag)
    tracks = load_tracks(tracks_file)
    stamps = sorted(s for s in tracks if s in truth)
    roles = world.roles()
    n = len(roles)
    ids: list[list[int | None]] = [[] for _ in range(n)]
    errors: list[float] = []
    first_seen = [None] * n
    in_view = {s: world.fully_in_view(s) for s in stamps[::1]}
    for s in stamps:
        m = match(truth[s][:, :2], tracks[s])
        for i in range(n):
            t = m.get(i)
            ids[i].append(None if t is None else t["id"])
            if t is not None and first_seen[i] is None and t["state"] == "confirmed":
                first_seen[i] = s
            if t is not None and t["state"] == "confirmed":
                errors.append(float(np.hypot(t["x"] - truth[s][i, 0], t["y"] - truth[s][i, 1])))
    switches, lost = {}, {}
    for i in range(n):
        seq = [v for v in ids[i] if v is not None]
        switches[i] = sum(a != b for a, b in zip(seq, seq[1:]))
        still = roles[i] in ("queue", "group")
        gaps = 0
        for k, s in enumerate(stamps):
            if first_seen[i] is None or s < first_seen[i]:
                continue
            # still people must be tracked (seen or remembered) to the end; moving ones
            # whenever they are fully in view
            if (still or in_view[s][i]) and ids[i][k] is None:
                gaps += 1
        lost[i] = gaps
    rmse = float(np.sqrt(np.mean(np.square(errors)))) if errors else float("nan")

    # the hidden queued person: longest run of frames hidden behind another while in the frame
    queue = [i for i, r in enumerate(roles) if r == "queue"]
    hidden = {i: [] for i in queue}
    for s in stamps:
        visible, alone = world.visibility(s)
        for i in queue:
            hidden[i].append(alone[i] > 500 and visible[i] < 0.05 * alone[i])
    who, (start, length) = max(((i, _longest(hidden[i])) for i in queue), key=lambda x: x[1][1])
    during = stamps[start : start + length]
    before = [v for v in ids[who][:start] if v is not None]
    held = [ids[who][stamps.index(s)] for s in during]
    err_hidden = []
    for s in during:
        t = next((t for t in tracks[s] if before and t["id"] == before[-1]), None)
        if t is not None:
            err_hidden.append(float(np.hypot(t["x"] - truth[s][who, 0], t["y"] - truth[s][who, 1])))
    occlusion = {
        "person": who,
        "hidden s": length / 10.0,
        "same id throughout": bool(before) and all(h == before[-1] for h in held),
        "max error m": max(err_hidden) if err_hidden else float("nan"),
    }
    # people fully in view at some time but never confirmed (their lost frames count from then)
    never = [
        f"{i} ({roles[i]})"
        for i in range(n)
        if first_seen[i] is None and any(in_view[s][i] for s in stamps)
    ]
    return {
        "id switches": sum(switches.values()),
        "frames lost": sum(lost.values()),
        "never tracked": never,
        "per person (role, switches, lost)": [(roles[i], switches[i], lost[i]) for i in range(n)],
        "confirmed RMSE m": rmse,
        "occlusion": occlusion,
        "leaver": _leaver(bag, tracks, stamps, truth, world),
    }


def _longest(flags: list[bool]) -> tuple[int, int]:
    best, start, run = (0, 0), 0, 0
    for k, v in enumerate(flags):
        run = run + 1 if v else 0
        if run == 1:
            start = k
        if run > best[1]:
            best = (start, run)
    return best


def _leaver(bag, tracks, stamps, truth, world) -> dict[str, object]:
    """When the memory of the leaver went, against the first scan that saw their spot free."""
    i = world.roles().index("leaver")
    # the leaver's track: the one matched to them just before they walk away
    t_leave = world.stamps()[0] + 20 * 10**9
    track_id = None
    for s in stamps:
        if s > t_leave:
            break
        t = match(truth[s][:, :2], tracks[s]).get(i)
        if t is not None:
            track_id = t["id"]
    if track_id is None:
        return {"tracked": False}
    spot = None
    for s in stamps:
        t = next((t for t in tracks[s] if t["id"] == track_id), None)
        if t is not None and t["state"] == "memory":
            spot = np.array([t["x"], t["y"]])
    gone = next(
        (s for s in stamps if s > t_leave and all(t["id"] != track_id for t in tracks[s])), None
    )
    first_free = None
    with Recording([bag], require_camera=False) as rec:
        scans = list(rec.scans())  # the whole TF history stays in the buffer (30 s)
        for scan in scans:
            if scan.stamp_ns < t_leave - 10**9 or spot is None:
                continue
            pose = rec.tf.lookup("odom", scan.frame_id, scan.stamp_ns)
            if view_spots(scan, pose, spot[None], ClearingConfig()).free[0]:
                first_free = scan.stamp_ns
                break
    # a frame uses the scan nearest in time (up to 50 ms after it): a removal on the frame
    # just before the first free scan is that scan's doing
    delay = None if gone is None or first_free is None else (gone - first_free) / 1e9
    return {
        "tracked": True,
        "memory at leave time": spot is not None,
        "lidar first saw the spot free at s": None
        if first_free is None
        else (first_free - world.stamps()[0]) / 1e9,
        "removed at s": None if gone is None else (gone - world.stamps()[0]) / 1e9,
        "removed after the lidar saw it free by s": delay,
        "target met (removed within 1 s, not before the lidar could see)": delay is not None
        and -0.05 <= delay <= 1.0,
    }


def bench_update(n_people: int = 20, frames: int = 300) -> float:
    """Median update time [ms] with ``n_people`` walking people observed every frame."""
    rng = np.random.default_rng(0)
    start = rng.uniform(-8, 8, (n_people, 2))
    vel = rng.uniform(-1, 1, (n_people, 2))
    cov = np.eye(2) * 0.01
    tr = Tracker()
    times = []
    for k in range(frames):
        ns = k * 100_000_000
        xy = start + vel * k * 0.1 + rng.normal(0, 0.05, (n_people, 2))
        obs = [PersonObservation(ns, p, cov) for p in xy]
        t0 = time.perf_counter()
        tr.update(ns, obs)
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times[10:]))


def main() -> None:
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, help="sample recording (default: the demo's cached one)")
    p.add_argument("--replay", type=Path, help="an existing replay output of that recording")
    args = p.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    from sampleworld.sprites import person_sprites
    from socialnav.demo import sample_recording

    # timed first: after a replay, the detector's and torch's thread pools keep spinning for a
    # while and would be timed too
    update_ms = bench_update()
    bag = args.bag or sample_recording()
    world = SampleWorld(person_sprites())
    with tempfile.TemporaryDirectory() as tmp:
        out = args.replay
        if out is None:
            from costmap.model import load_model
            from socialnav.replay.recording import replay_recording
            from socialnav.runtime import make_detector

            out = Path(tmp) / "replay"
            replay_recording([bag], out, make_detector(), load_model(), progress=False)
        res = evaluate(bag, out / "tracks.jsonl", world)
    for k, v in res.items():
        print(f"{k}: {v}")
    print(f"update time with 20 people: {update_ms:.3f} ms (median)")


if __name__ == "__main__":
    main()
