"""The whole pipeline on the sample recording: does the robot join the queue at its end, how fast,
and does memory stay flat?

    .venv/bin/python scripts/bench_replay.py [--bag DIR] [--repeat 10] [--baseline-frames N]

1. **Queue joining**: from the first frame where every queued person is tracked (seen or
   remembered), each processed frame's cost map is planned on from the robot to the goal and the
   path is judged by the costmap evaluation's criteria against the *true* people.
2. **Throughput**: processed frames per second with detection on every frame (by default at 640
   every ``FULL_EVERY`` frames and at 320 between; ``--full-every 1``: always 640), against a
   baseline pipeline that calls ultralytics' PyTorch predict at 640 on every frame (same run,
   the whole recording, about 40 s; ``--baseline-frames N``: its first N frames, for both),
   the two alternated ``--rounds`` times (default 2: a shared machine's speed wanders within a
   minute, so the ratio is of all rounds' frames per second of all rounds' time).
3. **Memory**: the sample replayed ``--repeat`` times in one process; peak RSS after each.
4. ``--cached-detections``: the sample replayed once more with the detector's answers of the
   first replay given back at once, in the same threads: what the rest of the pipeline costs
   (decoding, localisation, tracking, the network, the writers) and its CPU time a frame.
5. ``--closing N``: the model's closing of N cells instead of the shipped one (1: the network's
   maps as they are), to see what the closing decides in the queue's verdicts.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from costmap.evaluate import check_path, plan_scene
from costmap.model import CLOSING, load_model
from costmap.scenes import Scene
from sampleworld.sprites import person_sprites
from sampleworld.world import SampleWorld, read_ground_truth
from socialnav.config import FULL_EVERY, Config
from socialnav.demo import sample_recording
from socialnav.pipeline import FrameResult
from socialnav.replay.recording import replay_recording
from socialnav.runtime import load_runtime

#: Judging starts once every queue member has a track within this many metres [m].
MATCH = 0.6


def queue_joining(
    bag: Path, results: list[FrameResult], world: SampleWorld, match: float = MATCH
) -> dict[str, float]:
    """Does the planner on each frame's cost map join the queue at its end (ground truth
    scene), from the first frame on which every queue member has a track within ``match``;
    with no such frame, how near each member's nearest track came."""
    truth = read_ground_truth(bag)
    roles = world.roles()
    queue = tuple(i for i, r in enumerate(roles) if r == "queue")
    group = tuple(i for i, r in enumerate(roles) if r in ("group", "leaver"))
    t_leave = world.stamps()[0] + 20 * 10**9
    observed = False
    ok = total = 0
    reasons: dict[str, int] = {}
    nearest = np.full(len(queue), np.inf)
    for r in results:
        if r.costmap is None or r.goal_xy is None:
            continue
        ns = r.frame.rgbd.stamp_ns
        gt = truth[ns][:, :2]
        tracked = np.array([t.xy for t in r.tracks if t.state in ("confirmed", "memory")])
        if not observed:
            if len(tracked) == 0:
                continue
            d = np.linalg.norm(gt[list(queue)][:, None] - tracked[None], axis=2).min(axis=1)
            nearest = np.minimum(nearest, d)
            observed = bool(np.all(d <= match))
            if not observed:
                continue
        groups = (group,) if ns < t_leave else ()
        scene = Scene(gt - r.robot_xy, r.goal_xy - r.robot_xy, queue, groups)
        verdict = check_path(plan_scene(r.costmap.cost, scene), scene)
        total += 1
        ok += verdict == ""
        if verdict:
            reasons[verdict] = reasons.get(verdict, 0) + 1
    out = {
        "frames judged": total,
        "joins the queue at its end %": round(100.0 * ok / max(total, 1), 2),
    }
    if not observed:
        out["never judged: nearest track to each queue member, head first [m]"] = [
            round(float(v), 2) for v in nearest
        ]
    return out | {f"fails: {k}": v for k, v in reasons.items()}


class Cached:
    """The detector's answers of a replay, given back by frame index (``detect_at``) at once:
    the pipeline without the detector's cost, on the same schedule and threads."""

    def __init__(self, detector) -> None:
        self.answers = {}
        at = getattr(detector, "detect_at", None)
        self._detect = at if at is not None else lambda rgb, index, view: detector.detect(rgb)
        for name in ("precision", "concurrent", "streams"):
            if hasattr(detector, name):
                setattr(self, name, getattr(detector, name))

    def record(self, rgb, index: int, view=None):
        self.answers[index] = det = self._detect(rgb, index, view)
        return det

    def detect_at(self, rgb, index: int, view=None):
        return self.answers[index]


class Baseline:
    """The naive pipeline's detector: ultralytics' PyTorch predict on every frame."""

    def __init__(self) -> None:
        from perception.detector import UltralyticsDetector

        self.det = UltralyticsDetector(conf=0.25)

    def detect(self, rgb):
        return self.det.detect(rgb)


def _odd(text: str) -> int:
    """An odd number of cells ≥ 1 (argparse type)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1 or n % 2 == 0:
        msg = f"expected an odd number of cells ≥ 1, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return n


def main() -> None:
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, help="sample recording (default: the demo's cached one)")
    p.add_argument("--repeat", type=int, default=10, help="replays for the memory check")
    p.add_argument(
        "--baseline-frames", type=int, help="frames for the baseline (default: the recording)"
    )
    p.add_argument("--imgsz", type=int, default=640, help="detector image size")
    p.add_argument("--fast-imgsz", type=int, default=320, help="image size between full ones")
    p.add_argument(
        "--full-every", type=int, default=None, help="full size every N frames (default: replay's)"
    )
    p.add_argument(
        "--no-full-band",
        dest="full_band",
        action="store_false",
        help="the full size on the whole image, not on the far people's rows only",
    )
    p.add_argument("--skip-memory", action="store_true", help="leave out the memory check")
    p.add_argument(
        "--match",
        type=float,
        default=MATCH,
        help=f"judge once every queue member has a track within this [m] (default {MATCH})",
    )
    p.add_argument("--precision", default="auto", help="detector precision: auto, fp32, int8")
    p.add_argument("--conf", type=float, help="detection threshold (default: the config's)")
    p.add_argument("--threads", type=int, help="threads per detector stream (default: policy's)")
    p.add_argument("--streams", type=int, help="detector streams (default: the policy's)")
    p.add_argument("--skip-rerun", action="store_true", help="leave out the run with rerun on")
    p.add_argument("--rounds", type=int, default=2, help="ours and the baseline alternated")
    p.add_argument(
        "--closing",
        type=_odd,
        default=CLOSING,
        help=f"the model's closing in cells (default {CLOSING}; 1: the network's maps unclosed)",
    )
    p.add_argument(
        "--cached-detections",
        action="store_true",
        help="also the pipeline without the detector: its answers cached from the first replay",
    )
    args = p.parse_args()
    from hw import cpu_info

    print(f"cpu: {cpu_info().describe()}")  # figures differ by CPU class
    bag = args.bag or sample_recording()
    world = SampleWorld(person_sprites())
    every = FULL_EVERY if args.full_every is None else args.full_every
    cfg = Config(
        imgsz=args.imgsz,
        fast_imgsz=args.fast_imgsz,
        full_every=every,
        full_band=args.full_band,
        precision=args.precision,
        threads=args.threads,
        **({} if args.conf is None else {"conf": args.conf}),
    )
    rt = load_runtime(cfg, streams=args.streams)
    detector, model = rt.detector, rt.model
    if args.closing != CLOSING:
        model = load_model(cfg.model, threads=rt.threads.network, closing=args.closing)
        print(f"model: closing {args.closing}")
    between = ""
    if every > 1:
        rows = " on the far people's rows" if args.full_band else ""
        between = f", {args.fast_imgsz} between, full size every {every} frames{rows}"
    print(f"detector: {detector.precision}, imgsz {args.imgsz}{between}; {rt.threads.describe()}")
    results: list[FrameResult] = []
    with tempfile.TemporaryDirectory() as tmp:
        # compiled for each image size on its first frame: not counted
        replay_recording([bag], Path(tmp) / "warm", detector, model, progress=False, max_frames=8)
        cached = Cached(detector) if args.cached_detections else None
        if cached is not None:  # recorded in the counted replay itself: its cost is small
            detector.detect_at = cached.record
        try:
            s = replay_recording(
                [bag], Path(tmp) / "r0", detector, model, progress=False, sink=results.append
            )
        finally:
            if cached is not None:
                del detector.detect_at
        print(
            f"pipeline ({type(detector).__name__}): {s['fps']} frames/s, per frame [ms]: "
            + ", ".join(
                f"{k} {1000 * v / s['frames']['processed']:.1f}" for k, v in s["seconds"].items()
            )
            + " (stages overlap in four threads: they add up to more than the wall time)"
        )
        for k, v in queue_joining(bag, results, world, args.match).items():
            print(f"{k}: {v}")
        del results
        if cached is not None:
            cpu0 = time.process_time()
            c = replay_recording([bag], Path(tmp) / "c", cached, model, progress=False)
            cpu = (time.process_time() - cpu0) / c["frames"]["processed"]
            print(
                f"the pipeline without the detector (its answers cached): {c['fps']} frames/s, "
                f"{1000 * cpu:.1f} ms of CPU a frame (all threads)"
            )
        if not args.skip_rerun:
            from socialnav.viz.rerun_sink import RerunSink

            rerun = RerunSink(Path(tmp) / "sample.rrd", bag.name)
            try:
                with_rerun = replay_recording(
                    [bag], Path(tmp) / "rr", detector, model, progress=False, sink=rerun
                )
            finally:
                rerun.close()
            print(
                f"with the rerun recording on: {with_rerun['fps']} frames/s, "
                f"{with_rerun['fps'] / s['fps']:.2f}× of without (write "
                f"{1000 * with_rerun['seconds']['write'] / with_rerun['frames']['processed']:.1f}"
                " ms a frame, in its own thread)"
            )
        n = args.baseline_frames
        what = "the whole recording" if n is None else f"first {n} frames"
        baseline = Baseline()
        replay_recording([bag], Path(tmp) / "bw", baseline, model, progress=False, max_frames=4)
        ours: list[dict] = [s] if n is None else []
        base: list[dict] = []
        for k in range(max(1, args.rounds)):
            if len(ours) <= k:
                ours.append(
                    replay_recording(
                        [bag], Path(tmp) / f"o{k}", detector, model, progress=False, max_frames=n
                    )
                )
            base.append(
                replay_recording(
                    [bag], Path(tmp) / f"b{k}", baseline, model, progress=False, max_frames=n
                )
            )
            print(
                f"round {k + 1}: ours {ours[k]['fps']} frames/s, baseline {base[k]['fps']} "
                f"frames/s: {ours[k]['fps'] / base[k]['fps']:.2f}×"
            )

        def fps(runs: list[dict]) -> float:  # all rounds' frames over all rounds' time
            frames = sum(r["frames"]["processed"] for r in runs)
            return frames / sum(r["frames"]["processed"] / r["fps"] for r in runs)

        print(
            f"{what}, {len(base)} rounds: ours {fps(ours):.2f} frames/s, baseline (ultralytics "
            f"PyTorch predict) {fps(base):.2f} frames/s: {fps(ours) / fps(base):.2f}×"
        )
        peaks = []
        for i in range(0 if args.skip_memory else args.repeat):
            t0 = time.perf_counter()
            replay_recording(
                [bag], Path(tmp) / f"m{i}", detector, model, progress=False, force=True
            )
            peaks.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
            print(
                f"replay {i + 1}/{args.repeat}: {time.perf_counter() - t0:.1f} s, "
                f"peak RSS {peaks[-1]:.0f} MiB"
            )
    if peaks:
        print(
            f"peak RSS after 1 replay {peaks[0]:.0f} MiB, after {len(peaks)}: {peaks[-1]:.0f} MiB"
        )


if __name__ == "__main__":
    main()
