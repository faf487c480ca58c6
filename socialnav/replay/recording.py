"""One recording replayed into files: ``replay_recording`` streams it (bounded memory) through
the run loop and writes, under a hidden temporary name renamed only when complete
(docs/architecture.md, "Replay"):

- ``bag/``: a ROS 2 bag (mcap) with the cost maps and their people (``costmap_topic``,
  ``people_topic``);
- ``tracks.jsonl``: one line per processed frame;
- ``summary.json``: frames read, processed and skipped (with reasons), detections, tracks, the
  time spent in each stage, and its ``provenance`` (``socialnav.replay.provenance``).
"""

from __future__ import annotations

import json
import shutil
import time
from collections import Counter
from pathlib import Path
from typing import Any

from bags.reader import Recording
from bags.writer import OutputBag, publish, staging_dir
from calib.calibfile import Calibration
from calib.errors import CalibError
from costmap.model import CostModel
from perception.detector import Detector
from socialnav.config import Config
from socialnav.pipeline import (
    BagSink,
    FrameProcessor,
    FrameResult,
    ReplayError,
    Sink,
    TracksSink,
    calibration_file,
    run_frames,
)

__all__ = ["replay_recording"]


def _floor_calibration(cfg: Config, rec: Recording) -> Calibration:
    """``--calib auto``: the camera pose from the floor in the first frames."""
    from socialnav.calibrate import calibrate

    try:
        report = calibrate(rec.paths, robot_frame=cfg.robot_frame, sync=cfg.sync)
    except CalibError as err:
        msg = f"--calib auto: {err}"
        raise ReplayError(msg) from err
    return report.calibration()


def replay_recording(
    paths: list[Path],
    out: Path,
    detector: Detector,
    model: CostModel,
    cfg: Config = Config(),
    *,
    force: bool = False,
    progress: bool = True,
    quiet: bool = False,
    sink: Sink | None = None,
    max_frames: int | None = None,
) -> dict[str, Any]:
    """Replay one recording into ``out`` (see the module docstring); returns the summary.

    Raises:
        ReplayError: ``out`` exists without ``force``, or the calibration cannot be had.
        bags.errors.BagError: the recording cannot be read.
    """
    from tqdm import tqdm

    out = Path(out)
    if out.exists() and not force:
        msg = f"{out} exists; pass --force to replace it"
        raise ReplayError(msg)
    for p in paths:
        src = Path(p).resolve()
        if out.resolve() == src or src in out.resolve().parents:
            msg = f"refusing to write {out} into the input recording {p}"
            raise ReplayError(msg)
    stage = staging_dir(out)
    shutil.rmtree(stage, ignore_errors=True)
    tmp = stage / out.name
    tmp.mkdir(parents=True)
    name = paths[0].name
    t_start = time.perf_counter()
    try:
        from socialnav.replay.provenance import provenance

        made_from = provenance(cfg, paths)  # before reading: a change while it runs shows
        calibration = calibration_file(cfg)
        camera = calibration.camera if calibration is not None else None
        with Recording(
            paths,
            profile=cfg.profile,
            topics=cfg.topics,
            sync=cfg.sync,
            camera=camera,
            tf_target=None if cfg.calib is not None else cfg.world_frame,
            robot_frame=cfg.robot_frame,
        ) as rec:
            if cfg.calib == "auto":
                calibration = _floor_calibration(cfg, rec)
            proc = FrameProcessor(detector, model, cfg, calibration, name=name, quiet=quiet)
            bar = tqdm(desc=name, unit="frame", disable=not progress, leave=True)

            def count(r: FrameResult) -> None:
                bar.update(1)
                bar.set_postfix(people=sum(t.state != "tentative" for t in r.tracks), refresh=False)

            with (
                OutputBag(
                    tmp / "bag",
                    inputs=tuple(paths),
                    costmap_topic=cfg.costmap_topic,
                    people_topic=cfg.people_topic,
                ) as bag,
                open(tmp / "tracks.jsonl", "w") as tracks_file,
            ):
                sinks: list[Sink] = [BagSink(bag), TracksSink(tracks_file, proc.world), count]
                run_frames(
                    rec,
                    proc,
                    (),
                    background=[*sinks, *([sink] if sink else [])],
                    max_frames=max_frames,
                )
                bar.close()
                skipped = Counter(rec.skipped)
                duration = rec.duration_s
            if rec.pairing_note and not quiet:  # colour and depth never within the tolerance
                proc.log(f"warning: {name}: {rec.pairing_note}")
        summary = {
            "recording": [str(p) for p in paths],
            **({"recovered": rec.recovery.as_dict()} if rec.recovery else {}),
            **proc.summary(skipped, time.perf_counter() - t_start),
            "duration_s": None if duration is None else round(duration, 3),
            "provenance": made_from,
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    publish(stage, out)
    return summary
