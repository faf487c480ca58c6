"""The ``socialnav`` command."""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bags.errors import BagError
from calib.errors import CalibError
from costmap.errors import CostmapError
from perception.backends import PRECISIONS
from perception.errors import PerceptionError
from socialnav.config import FULL_EVERY, Config
from socialnav.errors import SocialnavError
from socialnav.live.protocol import LIFECYCLE
from tracking.errors import TrackingError

__all__ = ["main"]


class UserError(SocialnavError):
    """Bad input from the user: printed as one line, exit status 2."""


def _cmd_costmap(args: argparse.Namespace) -> int:
    import numpy as np

    from costmap.io import read_scene_file
    from costmap.model import load_model

    src = Path(args.scenes)
    if not src.is_file():
        raise UserError(f"scene file not found: {src}")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UserError(f"--out must name a .npz file, got {out}")
    if not out.parent.is_dir():
        raise UserError(f"output folder does not exist: {out.parent}")
    scenes = read_scene_file(src)
    model = load_model(args.model)
    costs = model.predict_scenes([(s.people, s.goal) for s in scenes])
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez_compressed(tmp, cost=costs.astype(np.float32))
    tmp.replace(out)
    dropped = sum(s.dropped for s in scenes)
    no_goal = sum(s.goal is None for s in scenes)
    print(f"wrote {len(scenes)} cost maps to {out}")
    if dropped:
        print(f"note: {dropped} people outside the 24 m grid were left out", file=sys.stderr)
    if no_goal:
        print(f"note: {no_goal} scenes have no goal (no queue can be recognised)", file=sys.stderr)
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from costmap.evaluate import evaluation_table, run_evaluation
    from costmap.model import DEFAULT_WEIGHTS, load_model
    from costmap.planner import PlannerConfig
    from costmap.scene_params import SET_GROUPS

    if args.cost_weight is not None and not 0 <= args.cost_weight < math.inf:
        raise UserError(f"--cost-weight must be finite and ≥ 0, got {args.cost_weight}")
    names = list(SET_GROUPS.get(args.set, (args.set,)))
    models = {"ours": load_model(args.model)}
    paper = (
        Path(args.paper_model) if args.paper_model else DEFAULT_WEIGHTS.parent / "paper.safetensors"
    )
    if paper.is_file():
        models["paper arch"] = load_model(paper)
    t0 = time.perf_counter()
    cfg = PlannerConfig()
    if args.cost_weight is not None:
        cfg = PlannerConfig(cost_weight=args.cost_weight)
    results = run_evaluation(names, models, n=args.n, seed=args.seed, workers=args.workers, cfg=cfg)
    print(evaluation_table(results))
    for name, model in models.items():
        print(
            f"{name}: {model.arch}, trained by: {model.meta.get('command', '?')}; "
            f"at the end: {model.meta.get('metrics', '?')}"
        )
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import os

    import torch

    from costmap.evaluate import quick_success
    from costmap.train import TrainConfig, native_precision, train

    if args.minutes is not None and not args.minutes > 0:
        raise UserError(f"--minutes must be positive, got {args.minutes}")
    cfg = TrainConfig(
        arch=args.arch,
        samples=args.samples,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        workers=args.workers,
        views=args.views,
        pos_weight=args.pos_weight,
        goal_weight=args.goal_weight,
        mouth_weight=args.mouth_weight,
        minutes=args.minutes,
        mixture=args.mixture,
        precision=args.precision if args.precision != "auto" else native_precision(args.device),
    )
    out = Path(args.out)
    if out.exists() and not (args.force or args.resume):
        raise UserError(f"{out} exists; pass --force to overwrite it or --resume to continue")
    torch.set_num_threads(args.threads or max(1, (os.cpu_count() or 1) - args.workers))
    command = "socialnav " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    try:
        metrics = train(
            cfg,
            out,
            resume=args.resume,
            command=command,
            evaluate=quick_success,
            device=args.device,
        )
    except (FileNotFoundError, ValueError) as err:
        raise UserError(str(err)) from err
    if os.environ.get("RANK", "0") == "0":  # under torchrun, process 0 wrote the weights
        print(f"wrote {out}: " + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items()))
    return 0


def _cmd_calib(args: argparse.Namespace) -> int:
    from socialnav.calibrate import calibrate

    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not args.force:
        raise UserError(f"{out} exists; pass --force to overwrite it")
    report = calibrate([Path(b) for b in args.bag], frames=args.frames)
    print("\n".join(report.lines()))
    if out is not None:
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(report.calibration().to_yaml(), encoding="utf-8")
        tmp.replace(out)
        print(f"wrote {out}")
    return 0


def _parse_goal(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--goal must be X,Y in metres, got {text!r}") from None
    if not all(map(math.isfinite, (x, y))):
        raise UserError(f"--goal must be finite, got {text!r}")
    return (x, y)


def _parse_topics(items: list[str]) -> dict[str, str]:
    from bags.frames import ROLES  # the one table of topic roles

    out = {}
    for item in items:
        role, _, topic = item.partition("=")
        if role not in ROLES or not topic:
            raise UserError(
                f"--topic must be ROLE=/topic with ROLE in {sorted(ROLES)}, got {item!r}"
            )
        out[role] = topic
    return out


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def _config(args: argparse.Namespace) -> Any:
    """The pipeline's configuration: the params file (``--params``), then the flags given."""
    from socialnav.config import KEYS, read_config

    flags = {k: getattr(args, k) for k in KEYS if getattr(args, k, None) is not None}
    if getattr(args, "topic", None):
        flags["topics"] = _parse_topics(args.topic)
    if getattr(args, "goal", None) is not None:
        flags["goal"] = _parse_goal(args.goal)
    base = read_config(args.params)
    if "topics" in flags:
        flags["topics"] = {**base.topics, **flags["topics"]}
    return base.from_mapping(flags, "command line", name=_flag, base=base)


def _cmd_replay(args: argparse.Namespace) -> int:
    from socialnav.replay.collection import find_recordings, run_replays

    paths = [Path(b) for b in args.bag]
    try:
        find_recordings(paths, exclude=Path(args.out))  # bad paths said before any work
    except ValueError as err:
        raise UserError(str(err)) from err
    cfg = _config(args)
    runner = None
    if args.ray is not None:
        from socialnav.replay.cluster import ray_runner

        runner = ray_runner(None if args.ray == "auto" else args.ray, actors=args.jobs)
    try:
        rows = run_replays(
            paths, Path(args.out), cfg, force=args.force, jobs=args.jobs or 1, runner=runner
        )
    except ValueError as err:
        raise UserError(str(err)) from err
    return 0 if all(r["status"] != "failed" for r in rows) else 2


def _cmd_sample_bag(args: argparse.Namespace) -> int:
    from sampleworld.sprites import person_sprites
    from sampleworld.world import write_sample

    out = Path(args.out)
    if args.ros1 and out.suffix != ".bag":
        raise UserError(f"a ROS 1 recording is one .bag file; got {out}")
    if out.exists() and not args.force:
        raise UserError(f"{out} exists; pass --force to replace it")
    try:
        sprites = person_sprites()
        write_sample(out, sprites, ros1=args.ros1, force=args.force, seed=args.seed)
    except FileNotFoundError as err:
        raise UserError(str(err)) from err
    kind = "ROS 1 bag (tiago-ros1 topics)" if args.ros1 else "ROS 2 bag, mcap (tiago-ros2 topics)"
    print(f"wrote {out}: {kind}, persons cut out of ultralytics' bus.jpg ({len(sprites)} sprites)")
    return 0


def _cmd_quantize(args: argparse.Namespace) -> int:
    import shutil

    from perception.backends import ensure_int8, int8_current, int8_folder
    from perception.weights import default_weights
    from sampleworld.sprites import calibration_images

    try:
        folder = int8_folder(default_weights())
        if args.force:
            shutil.rmtree(folder, ignore_errors=True)
        elif int8_current(folder):
            print(f"{folder} exists (pass --force to quantize again)")
        ensure_int8(calibration_images, progress=True)
    except FileNotFoundError as err:
        raise UserError(str(err)) from err
    record = json.loads((folder / "calibration.json").read_text())
    gate = record["gate"]
    print(f"INT8 detector: {folder}")
    print(f"calibrated on {record['calibration_images']} images of {record['source']}")
    for size in record["sizes"]:
        g = gate[str(size)]
        print(
            f"  {size}: {g['found']}/{g['boxes']} FP32 boxes found (recall {g['recall']:.3f}), "
            f"median IoU {g['median_iou']:.3f}, {g['extra']} extra"
        )
    print(f"gate ({gate['rule']}): {'passed' if gate['passed'] else 'FAILED'}")
    return 0 if gate["passed"] else 1


def _cmd_live(args: argparse.Namespace) -> int:
    from socialnav.live.node import run_live

    if args.max_frames is not None and args.max_frames < 1:
        raise UserError(f"--max-frames must be 1 or more, not {args.max_frames}")
    cfg = _config(args)
    summary = run_live(
        cfg,
        ros1=args.ros1,
        max_frames=args.max_frames,
        ros_args=args.ros_args,
        lifecycle=args.lifecycle,
    )
    if summary is None:
        print("socialnav live: never configured, nothing processed", file=sys.stderr)
        return 0
    f = summary["frames"]
    why = f" {summary['skipped']}" if summary["skipped"] else ""
    print(
        f"socialnav live: {f['processed']} frames processed, {f['costmaps']} cost maps published, "
        f"{f['skipped']} skipped{why}, {summary['tracks']} people tracked, "
        f"{summary['tracking_restarts']} tracking restarts, {summary['fps']} frames/s from the "
        "first frame to the end",
        file=sys.stderr,
    )
    return 0


def _cmd_sim(args: argparse.Namespace) -> int:
    from sim.batch import episode_plan, run_set, summarise, table, write_set
    from sim.episode import CONDITIONS, PIPELINE
    from sim.world import SCENARIOS

    scenarios = _choices(args.scenarios, SCENARIOS, "--scenarios")
    conditions = _choices(args.conditions, (*CONDITIONS, PIPELINE), "--conditions", CONDITIONS)
    if args.seed < 0:
        raise UserError(f"--seed must be ≥ 0, got {args.seed}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out must name a folder, got the file {out}")
    done = [out / n for n in ("summary.json", "episodes.jsonl") if (out / n).exists()]
    if done and not args.gif and not args.force:
        try:
            was = json.loads((out / "summary.json").read_text())["command"]
            was = f" ({was})"
        except (OSError, ValueError, KeyError, TypeError):
            was = ""
        raise UserError(
            f"{done[0]} holds an earlier set of episodes{was}; pass --force to replace it, "
            "or choose another --out"
        )
    from costmap.model import load_model

    # here, not first in each worker: a bad --model is one line before any episode runs
    model = load_model(args.model, threads=1)
    if args.gif:
        from sim.animate import animate
        from sim.episode import run_episode

        scenario, _, seed = args.gif.partition(":")
        if scenario not in SCENARIOS or not seed.isdigit():
            raise UserError(
                f"--gif takes SCENARIO:SEED, e.g. queue-side:3, a scenario of "
                f"{', '.join(SCENARIOS)}; got {args.gif!r}"
            )
        eps = []
        for c in conditions:
            if c == PIPELINE:
                from sampleworld.sprites import person_sprites
                from socialnav.runtime import load_runtime
                from socialnav.simulate import run_pipeline_episode

                rt = load_runtime(Config(model=args.model), cpus=1)
                rec = out / "recordings" / f"{scenario}-{seed}"
                ep, _ = run_pipeline_episode(
                    scenario, int(seed), rt, person_sprites(), rec, record=True
                )
                print(f"{c}: the recording: {rec} (socialnav replay {rec} --rerun FILE.rrd)")
                eps.append(ep)
            else:
                eps.append(run_episode(scenario, int(seed), c, model, record=True))
        for ep in eps:
            m = ep.metrics
            print(
                f"{m.condition}: success {m.success}, cut-in {m.cut_in}, group intrusion "
                f"{m.group_intrusion}, collisions {m.collisions}, {m.duration} s {m.why}"
            )
        path = animate(eps, out / f"{scenario}-{seed}.gif")
        print(f"wrote {path}")
        return 0
    t0 = time.perf_counter()
    fast = [c for c in conditions if c != PIPELINE]
    rows = (
        run_set(
            args.episodes,
            scenarios=scenarios,
            conditions=fast,
            seed=args.seed,
            jobs=args.jobs,
            weights=args.model,
            progress=not args.quiet,
        )
        if fast
        else []
    )
    if PIPELINE in conditions:
        from socialnav.simulate import run_pipeline_set

        plan = episode_plan(args.episodes, scenarios, args.seed)
        rows += run_pipeline_set(
            plan, out, jobs=args.jobs or len(os.sched_getaffinity(0)), progress=not args.quiet
        )
    seconds = time.perf_counter() - t0
    from hw import cpu_info

    cpu = cpu_info().describe()  # a set's time differs between CPU classes
    meta = {
        "command": "socialnav " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "episodes": args.episodes,
        "scenarios": scenarios,
        "seed": args.seed,
        "seconds": round(seconds, 1),
        "cpu": cpu,
    }
    write_set(rows, out, meta)
    print(table(summarise(rows)))
    print(
        f"{len(rows)} episodes in {seconds:.0f} s ({cpu}); {out / 'summary.json'}, "
        f"{out / 'episodes.jsonl'}"
    )
    return 0


def _choices(
    value: str, allowed: Sequence[str], option: str, everything: Sequence[str] | None = None
) -> list[str]:
    """Comma-separated names of ``allowed``; ``all``: ``everything`` (default: ``allowed``)."""
    names = [v for v in value.split(",") if v] if value != "all" else list(everything or allowed)
    bad = [v for v in names if v not in allowed]
    if bad or not names:
        unknown = ", ".join(bad) or "nothing given"
        raise UserError(f"{option}: unknown {unknown}; choose from all, {', '.join(allowed)}")
    return names


def _cmd_demo(args: argparse.Namespace) -> int:
    from socialnav.demo import run_demo

    cfg = _config(args)
    run_demo(Path(args.out), device=cfg.device)
    return 0


def _pipeline_options(p: argparse.ArgumentParser, live: bool = False) -> None:
    """The pipeline's options (``socialnav.config``): flags override the params file."""
    p.add_argument("--params", help="params YAML (the options below, with _ for -)")
    p.add_argument(
        "--profile",
        choices=["auto", "tiago-ros1", "tiago-ros2"],
        help="topic defaults (default: auto: "
        + ("TIAGo's of the node's ROS version)" if live else "detected)"),
    )
    p.add_argument(
        "--topic", action="append", default=[], metavar="ROLE=TOPIC", help="override a topic"
    )
    p.add_argument("--calib", help="calibration YAML, or 'auto' (floor estimate); default: TF")
    p.add_argument("--goal", help="goal X,Y in the world frame (default: the goal topic)")
    p.add_argument("--world-frame", dest="world_frame", help="fixed frame (default: odom)")
    p.add_argument("--robot-frame", dest="robot_frame", help="base frame (default: base_footprint)")
    p.add_argument("--every", type=int, help="run the network every N frames (default: 1)")
    p.add_argument(
        "--detector",
        choices=["auto", "pytorch", "openvino", "onnx"],
        help="detector backend (default: the fastest installed)",
    )
    p.add_argument("--imgsz", type=int, help="detector image size (default: 640)")
    p.add_argument(
        "--fast-imgsz",
        dest="fast_imgsz",
        type=int,
        help="detector image size between full-size frames (default: 320)",
    )
    p.add_argument(
        "--full-every",
        dest="full_every",
        type=int,
        metavar="N",
        help=f"detect at --imgsz every N frames, at --fast-imgsz between (default: {FULL_EVERY};"
        " 1: always)",
    )
    p.add_argument(
        "--no-full-band",
        dest="full_band",
        action="store_false",
        default=None,
        help="the full size on the whole image (by default it looks only at the rows where "
        "people beyond the fast size's reach can stand, which needs the world frame's floor "
        "at z = 0)",
    )
    p.add_argument("--conf", type=float, help="detector confidence (default: 0.25)")
    p.add_argument(
        "--precision",
        choices=PRECISIONS,
        help="detector precision: auto (INT8 where this CPU runs it and the INT8 model passed "
        "its gate against FP32; the default), fp32, int8",
    )
    p.add_argument(
        "--threads",
        type=int,
        metavar="N",
        help="the detector's threads (default: half the CPUs, at least 1: the rest of the "
        "pipeline runs beside it)",
    )
    _device_option(p)
    p.add_argument("--model", help="social cost model weights (default: the shipped model)")
    p.add_argument(
        "--rerun-depth",
        dest="rerun_depth",
        choices=["reduced", "full"],
        help="rerun: depth at 1/4 resolution on every 2nd frame (reduced, the default; "
        "≈0.7 MB/s in all) or in full on every frame (full, ≈5 MB/s)",
    )
    p.add_argument(
        "--laser-people",
        dest="laser_people",
        action="store_true",
        default=None,
        help="people from the base laser too, where the camera sees no one (off by default: "
        "chair and table legs look like people's; the simulation's episodes need it to replay "
        "to the same maps)",
    )
    p.add_argument(
        "--pair-tolerance-ms",
        "--pair-tolerance",
        dest="pair_tolerance_ms",
        type=float,
        metavar="MS",
        help="largest colour-depth stamp difference of a frame [ms] (default: 16.7)",
    )
    p.add_argument(
        "--scan-tolerance-ms",
        dest="scan_tolerance_ms",
        type=float,
        metavar="MS",
        help="largest image-scan stamp difference [ms] (default: 100)",
    )
    if live:
        p.add_argument(
            "--max-wait-ms",
            dest="max_wait_ms",
            type=float,
            metavar="MS",
            help="longest wait for an image's depth, scan and TF [ms] (default: 500)",
        )


def _device_option(p: argparse.ArgumentParser) -> None:
    """``--device`` (the ``device`` option of ``socialnav.config``)."""
    p.add_argument(
        "--device",
        metavar="DEVICE",
        help="where the detector runs: cpu (default), cuda, cuda:N, or auto: cuda when torch "
        "sees a GPU (there the auto detector is pytorch)",
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="socialnav",
        description="Learned social cost maps for human-aware path planning (queues, groups).",
    )
    talk = p.add_mutually_exclusive_group()
    talk.add_argument(
        "-v", "--verbose", action="store_true", help="the libraries' debug messages too"
    )
    talk.add_argument(
        "-q", "--quiet", action="store_true", help="warnings and errors only (no notes)"
    )
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="run the model on sample scenes and draw them")
    d.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    _device_option(d)
    d.set_defaults(func=_cmd_demo, params=None)

    c = sub.add_parser("costmap", help="social cost maps for scenes in a JSON Lines file")
    c.add_argument(
        "--scenes", required=True, help='JSONL: {"people": [[x, y], ...], "goal": [x, y] | null}'
    )
    c.add_argument("--out", required=True, help="output .npz with cost (N, 120, 120)")
    c.add_argument("--model", help="weights (.safetensors); default: the shipped model")
    c.set_defaults(func=_cmd_costmap)

    from costmap.scene_params import DEFAULT_MIXTURE, MIXTURES, SET_GROUPS, TEST_SETS

    e = sub.add_parser("eval", help="success rates on the paper's test sets and past its limits")
    e.add_argument(
        "--set",
        choices=[*TEST_SETS, *SET_GROUPS],
        default="all",
        help="a test set or a selection: paper (its three sets), sparse, all-limits, all (default)",
    )
    e.add_argument("--n", type=int, help="scenes per set (default: the stored sets' sizes)")
    e.add_argument(
        "--seed", type=int, help="draw new sets with this seed (default: the fixed sets)"
    )
    e.add_argument("--model", help="weights to evaluate; default: the shipped model")
    e.add_argument("--paper-model", help="weights of the paper architecture to compare with")
    e.add_argument("--workers", type=int, default=2, help="planning processes (default: 2)")
    e.add_argument(
        "--cost-weight",
        type=float,
        help="how much the planner lengthens a step per unit of social cost below 0.5 "
        "(default: 4.064, as Nav2's NavFn; the evaluation used 1 before 2026-12-17)",
    )
    e.set_defaults(func=_cmd_eval)

    k = sub.add_parser("calib", help="estimate the camera pose from the floor; compare with TF")
    k.add_argument("bag", nargs="+", help="a recording (ROS 1 .bag or ROS 2 folder; parts of one)")
    k.add_argument("--out", help="write the estimate as a calibration YAML file")
    k.add_argument("--frames", type=int, default=10, help="frames to use (default: 10)")
    k.add_argument("--force", action="store_true", help="overwrite --out")
    k.set_defaults(func=_cmd_calib)

    r = sub.add_parser("replay", help="replay recordings: people, tracks and social cost maps")
    r.add_argument(
        "bag",
        nargs="+",
        metavar="PATH",
        help="recordings (ROS 1 .bag files, ROS 2 bag folders) or folders searched for them",
    )
    r.add_argument(
        "--out",
        required=True,
        help="output folder; with several recordings or a folder its tree is mirrored here",
    )
    r.add_argument(
        "--jobs",
        type=int,
        help="recordings replayed in parallel (default 1; with --ray: actors, one per CPU)",
    )
    r.add_argument(
        "--ray",
        nargs="?",
        const="auto",
        metavar="ADDRESS",
        help="replay on a Ray cluster: auto (default; RAY_ADDRESS or this machine's), HOST:PORT "
        "or ray://HOST:10001 (needs the cluster extra)",
    )
    r.add_argument(
        "--force", action="store_true", help="replay again recordings whose outputs are complete"
    )
    r.add_argument(
        "--rerun", help="write a rerun recording (.rrd; a folder: one per bag), or a viewer URL"
    )
    _pipeline_options(r)
    r.set_defaults(func=_cmd_replay)

    v = sub.add_parser(
        "live",
        help="run as a ROS node on the robot (social cost maps live)",
        description="Options after --ros-args go to ROS 2 (-p NAME:=VALUE, --params-file F, "
        "-r __node:=NAME); NAME:=VALUE arguments (roslaunch's) to ROS 1.",
    )
    ros = v.add_mutually_exclusive_group(required=True)
    ros.add_argument("--ros1", action="store_true", help="a ROS 1 node (rospy)")
    ros.add_argument("--ros2", action="store_true", help="a ROS 2 node (rclpy)")
    v.add_argument("--max-frames", type=int, help="stop after processing this many frames")
    v.add_argument("--rerun", help="write a rerun recording (.rrd) or stream to a viewer URL")
    v.add_argument(
        "--lifecycle",
        choices=LIFECYCLE,
        default="off",
        help="ROS 2: a managed (lifecycle) node that waits for configure and activate "
        "(nav2_lifecycle_manager), or one that makes both itself (autostart); default: off, "
        "a plain node",
    )
    _pipeline_options(v, live=True)
    v.set_defaults(func=_cmd_live)

    q = sub.add_parser(
        "quantize",
        help="make the INT8 detector (NNCF, on the sample world's frames) and check it against "
        "FP32; replay and live make it on first use",
    )
    q.add_argument("--force", action="store_true", help="quantize again, replacing the cache")
    q.set_defaults(func=_cmd_quantize)

    s = sub.add_parser(
        "sim", help="closed loop: the robot drives among simulated people on its own map"
    )
    s.add_argument("--episodes", type=int, default=60, help="episodes per condition (default 60)")
    s.add_argument("--scenarios", default="all", help="comma-separated, or all (default)")
    s.add_argument(
        "--conditions",
        default="all",
        help="none, proxemic, ours-truth, ours-perception, comma-separated, or all (default: "
        "those four); ours-pipeline: rendered RGB-D through the whole pipeline, each episode "
        "recorded in OUT/recordings/",
    )
    s.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    s.add_argument("--jobs", type=int, help="worker processes (default: one per CPU)")
    s.add_argument("--model", help="social cost weights (default: the shipped model)")
    s.add_argument("--out", default="out/sim", help="output folder (default out/sim)")
    s.add_argument(
        "--gif", metavar="SCENARIO:SEED", help="one episode under each condition, as a GIF"
    )
    s.add_argument(
        "--force", action="store_true", help="replace an earlier set of episodes in --out"
    )
    s.set_defaults(func=_cmd_sim)

    b = sub.add_parser("sample-bag", help="write the synthetic TIAGo sample recording")
    b.add_argument("out", help="ROS 2 bag folder to create (with --ros1: a .bag file)")
    b.add_argument("--ros1", action="store_true", help="a ROS 1 .bag with the tiago-ros1 topics")
    b.add_argument("--seed", type=int, default=0, help="sensor noise seed (default: 0)")
    b.add_argument("--force", action="store_true", help="replace OUT")
    b.set_defaults(func=_cmd_sample_bag)

    t = sub.add_parser(
        "train",
        help="train a network on generated scenes",
        description="Train a network on generated scenes. Under torchrun with several processes "
        "it trains data-parallel (gloo on the CPU, nccl on GPUs); process 0 writes the files.",
    )
    t.add_argument("--out", required=True, help="weights file to write (.safetensors)")
    t.add_argument("--arch", default="sunet", choices=["sunet", "paper"])
    t.add_argument(
        "--samples",
        type=int,
        default=200_000,
        help="fresh samples per epoch and process (N processes: N times as many, same steps)",
    )
    t.add_argument("--epochs", type=int, default=3)
    t.add_argument(
        "--batch-size",
        type=int,
        default=64,
        help="samples per step and process (N processes: N times larger steps; default: 64)",
    )
    t.add_argument("--lr", type=float, default=3e-3)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--workers", type=int, default=1, help="data-generating processes per process")
    t.add_argument(
        "--threads",
        type=int,
        help="torch threads per process (default: the CPUs left by the data workers, at least 1)",
    )
    t.add_argument(
        "--device",
        choices=["cpu", "cuda"],
        help="where to train (cuda: one GPU per process); default: cuda when available",
    )
    t.add_argument(
        "--mixture",
        choices=list(MIXTURES),
        default=DEFAULT_MIXTURE,
        help="training scenes: limits (the shipped weights; the default) or paper (the paper's "
        "families only; costmap/MODEL.md)",
    )
    t.add_argument(
        "--precision",
        choices=["auto", "bf16", "fp32"],
        default="auto",
        help="bf16: the forward pass under bfloat16 autocast (2.2x faster steps on a CPU with "
        "AMX); fp32: all in float32; auto (the default): bf16 on a GPU or a CPU with bf16 "
        "units (AMX, AVX-512 BF16), fp32 elsewhere, where bf16 is emulated and slower",
    )
    t.add_argument(
        "--minutes",
        type=float,
        help="wall-clock budget: the learning rate decays over it and training stops when it is "
        "spent (--samples/--epochs then only bound the steps; evaluation does not count)",
    )
    t.add_argument(
        "--views",
        type=int,
        default=2,
        choices=range(1, 9),
        metavar="1..8",
        help="dihedral views taken from each generated scene (default: 2)",
    )
    t.add_argument("--pos-weight", type=float, default=1.5, help="loss weight of obstacle cells")
    t.add_argument("--goal-weight", type=float, default=2.0, help="extra weight near the goal")
    t.add_argument(
        "--mouth-weight", type=float, default=4.0, help="extra weight on queue entrances"
    )
    t.add_argument(
        "--resume",
        action="store_true",
        help="continue from OUT.ckpt (with as many processes as the run that wrote it)",
    )
    t.add_argument("--force", action="store_true", help="overwrite OUT")
    t.set_defaults(func=_cmd_train)
    return p


def _one_line_warnings() -> None:
    """Our own warnings (a recording recovered from damage) as one ``warning:`` line each."""
    import warnings

    from bags.recover import RecoveredWarning

    shown = warnings.showwarning
    if getattr(shown, "socialnav", False):
        return

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, RecoveredWarning):
            print(f"warning: {message}", file=sys.stderr)
        else:
            shown(message, category, *args, **kwargs)

    show.socialnav = True  # type: ignore[attr-defined]
    warnings.showwarning = show


def _logging(verbose: bool, quiet: bool) -> None:
    """The libraries' log records on stderr, one line each, prefixed as the command's own."""
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("socialnav: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)
    for noisy in ("nncf", "openvino", "ray", "urllib3", "matplotlib"):
        logging.getLogger(noisy).setLevel(logging.WARNING if not verbose else logging.INFO)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for bad input, with one line on stderr).

    Sets the offline settings first (``stay_offline``): the command never downloads or
    installs anything, nor sends OpenVINO's telemetry.
    """
    from perception.detector import stay_offline

    stay_offline()  # before anything imports ultralytics or OpenVINO, which read them then
    _one_line_warnings()
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    command = next((a for a in argv if not a.startswith("-")), None)
    if command == "live":
        # ROS's own arguments: everything from --ros-args (ROS 2), NAME:=VALUE remaps (ROS 1,
        # as roslaunch appends __name:= and __log:=)
        if "--ros-args" in argv:
            k = argv.index("--ros-args")
            argv, ros_args = argv[:k], argv[k:]
        ros_args = [a for a in argv if ":=" in a] + ros_args
        argv = [a for a in argv if ":=" not in a]
    args = _parser().parse_args(argv)
    args.ros_args = ros_args
    _logging(args.verbose, args.quiet)
    for name in (
        "n",
        "samples",
        "epochs",
        "batch_size",
        "workers",
        "threads",
        "frames",
        "jobs",
        "episodes",
    ):
        value = getattr(args, name, None)
        if value is not None and value < (0 if name == "workers" else 1):
            print(f"socialnav: error: --{name.replace('_', '-')} must be positive", file=sys.stderr)
            return 2
    try:
        return int(args.func(args))
    except (
        SocialnavError,
        BagError,
        CalibError,
        CostmapError,
        PerceptionError,
        TrackingError,
    ) as err:  # each package's base: one line, never a traceback (docs/architecture.md)
        print(f"socialnav: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("socialnav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
