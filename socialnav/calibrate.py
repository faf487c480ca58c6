"""``socialnav calib BAG``: estimate the camera pose from the floor and compare it with TF."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bags.reader import Recording, SyncConfig
from calib.calibfile import Calibration, body_rpy
from calib.errors import CalibError, TfLookupError
from calib.floor import FloorEstimate, estimate_floor

__all__ = ["CalibReport", "calibrate"]


@dataclass(frozen=True)
class CalibReport:
    """Median floor estimate over frames, and TF's view of the same quantities when known."""

    estimate: FloorEstimate
    frames: int
    camera_frame: str
    robot_frame: str
    tf_height: float | None = None
    tf_pitch: float | None = None
    tf_roll: float | None = None

    def lines(self) -> list[str]:
        e = self.estimate
        out = [
            f"floor estimate from {self.frames} frames (camera {self.camera_frame}):",
            f"  height {e.height:.3f} m, pitch {np.rad2deg(e.pitch):.2f}° (down), "
            f"roll {np.rad2deg(e.roll):.2f}°",
        ]
        if self.tf_height is not None and self.tf_pitch is not None and self.tf_roll is not None:
            out.append(
                f"TF {self.robot_frame} → {self.camera_frame}: height {self.tf_height:.3f} m, "
                f"pitch {np.rad2deg(self.tf_pitch):.2f}°, roll {np.rad2deg(self.tf_roll):.2f}°"
            )
            out.append(
                f"  difference: height {e.height - self.tf_height:+.3f} m, "
                f"pitch {np.rad2deg(e.pitch - self.tf_pitch):+.2f}°, "
                f"roll {np.rad2deg(e.roll - self.tf_roll):+.2f}°"
            )
        else:
            out.append(f"no TF from {self.robot_frame} to the camera in this recording")
        return out

    def calibration(self) -> Calibration:
        return Calibration(self.robot_frame, self.camera_frame, self.estimate.pose(), None)


def calibrate(
    paths: list[Path],
    *,
    frames: int = 10,
    robot_frame: str = "base_footprint",
    sync: SyncConfig = SyncConfig(),
    seed: int = 0,
) -> CalibReport:
    """Fit the floor in up to ``frames`` RGB-D frames; the median of the estimates.

    Raises:
        BagError: unreadable recording or topics.
        CalibError: no frame shows the floor.
    """
    rng = np.random.default_rng(seed)
    estimates: list[FloorEstimate] = []
    tf_vals: list[tuple[float, float, float]] = []
    camera_frame = ""
    last_error = "no RGB-D frames in the recording"
    with Recording(paths, sync=sync) as rec:
        for frame in rec.frames():
            camera_frame = frame.rgbd.camera.frame_id
            try:
                estimates.append(estimate_floor(frame.rgbd.depth, frame.rgbd.camera, rng))
            except CalibError as err:
                last_error = str(err)
                continue
            try:
                pose = rec.tf.lookup(robot_frame, camera_frame, frame.rgbd.stamp_ns)
            except TfLookupError:
                pass
            else:
                roll, pitch, _ = body_rpy(pose.rotation)
                tf_vals.append((float(pose.translation[2]), pitch, roll))
            if len(estimates) >= frames:
                break
    last_error = rec.pairing_note or last_error  # no frame: how far colour and depth missed
    if not estimates:
        msg = f"cannot estimate the floor: {last_error}"
        raise CalibError(msg)
    h, p, r = (
        float(np.median([getattr(e, k) for e in estimates])) for k in ("height", "pitch", "roll")
    )
    normal = np.array([-np.cos(p) * np.sin(r), -np.cos(p) * np.cos(r), -np.sin(p)])
    median = FloorEstimate(
        normal, h, p, r, int(np.median([e.inliers for e in estimates])), estimates[0].points
    )
    tf_h = tf_p = tf_r = None
    if tf_vals:
        tf_h, tf_p, tf_r = (float(v) for v in np.median(np.asarray(tf_vals), axis=0))
    return CalibReport(median, len(estimates), camera_frame, robot_frame, tf_h, tf_p, tf_r)
