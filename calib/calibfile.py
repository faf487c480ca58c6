"""Calibration files (YAML): the camera's pose in the robot frame and optional intrinsics.

For recordings without TF or camera info. Format::

    robot_frame: base_footprint        # the robot frame (REP 105)
    camera_frame: xtion_rgb_optical_frame
    camera_pose:                       # the camera body (x forward, y left, z up) in robot_frame
      xyz: [0.07, 0.02, 1.25]          # [m]
      rpy_deg: [0.0, 15.0, 0.0]        # roll, pitch (positive looks down), yaw [deg]
    intrinsics:                        # optional; else the recording's camera_info
      width: 640
      height: 480
      K: [522.2, 0.0, 320.5, 0.0, 522.2, 240.5, 0.0, 0.0, 1.0]
      D: [0.0, 0.0, 0.0, 0.0, 0.0]
      distortion_model: plumb_bob

The optical frame (x right, y down, z forward) follows from the body by the fixed REP 103
rotation, so ``rpy_deg: [0, 0, 0]`` is a camera looking straight along the robot's x axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from calib.camera import CameraModel
from calib.errors import CalibError
from calib.transform import Transform, rpy_to_matrix

__all__ = ["BODY_FROM_OPTICAL", "Calibration", "body_rpy", "camera_pose", "read_calibration"]

#: Rotation from the optical frame (x right, y down, z forward) to a body frame (x forward,
#: y left, z up).
BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def body_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch (positive looks down), yaw [rad] of the camera body for an optical-frame
    rotation in the robot frame (inverse of ``camera_pose``'s rotation)."""
    body = np.asarray(rotation) @ BODY_FROM_OPTICAL.T
    pitch = float(np.arcsin(np.clip(-body[2, 0], -1.0, 1.0)))
    return (
        float(np.arctan2(body[2, 1], body[2, 2])),
        pitch,
        float(np.arctan2(body[1, 0], body[0, 0])),
    )


def camera_pose(xyz: np.ndarray, roll: float, pitch: float, yaw: float) -> Transform:
    """Pose of the optical frame in the robot frame from the body's position [m] and rpy [rad]."""
    return Transform(rpy_to_matrix(roll, pitch, yaw) @ BODY_FROM_OPTICAL, np.asarray(xyz, float))


@dataclass(frozen=True)
class Calibration:
    """A camera's calibration.

    Attributes:
        robot_frame: frame the pose is given in.
        camera_frame: the camera's optical frame.
        pose: optical frame → robot frame.
        camera: intrinsics, or None to use the recording's camera_info.
    """

    robot_frame: str
    camera_frame: str
    pose: Transform
    camera: CameraModel | None = None

    def to_yaml(self) -> str:
        """The file format above (inverse of ``read_calibration``)."""
        roll, pitch, yaw = body_rpy(self.pose.rotation)
        doc: dict[str, object] = {
            "robot_frame": self.robot_frame,
            "camera_frame": self.camera_frame,
            "camera_pose": {
                "xyz": [round(float(v), 6) for v in self.pose.translation],
                "rpy_deg": [round(float(np.rad2deg(a)), 6) for a in (roll, pitch, yaw)],
            },
        }
        if self.camera is not None:
            doc["intrinsics"] = {
                "width": self.camera.width,
                "height": self.camera.height,
                "K": [float(v) for v in self.camera.K.ravel()],
                "D": [float(v) for v in self.camera.D],
                "distortion_model": self.camera.distortion_model,
            }
        return yaml.safe_dump(doc, sort_keys=False)


def _floats(value: object, n: int, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        msg = f"{where}: expected {n} numbers, got {value!r}"
        raise CalibError(msg) from err
    if len(arr) != n or not np.all(np.isfinite(arr)):
        msg = f"{where}: expected {n} finite numbers, got {value!r}"
        raise CalibError(msg)
    return arr


def read_calibration(path: str | Path) -> Calibration:
    """Read a calibration file.

    Raises:
        CalibError: unreadable file or a missing/invalid field, naming the file and field.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        # one line: a YAML error's text spans several (the line quoted, a caret)
        why = str(err).splitlines()[0].strip() if str(err) else type(err).__name__
        if isinstance(err, yaml.MarkedYAMLError) and err.problem_mark is not None:
            why = f"{err.problem} at line {err.problem_mark.line + 1}"
        msg = f"{path}: cannot read calibration ({why})"
        raise CalibError(msg) from err
    if not isinstance(doc, dict) or not isinstance(doc.get("camera_pose"), dict):
        msg = f"{path}: expected a mapping with camera_pose: {{xyz, rpy_deg}}"
        raise CalibError(msg)
    pose = doc["camera_pose"]
    xyz = _floats(pose.get("xyz"), 3, f"{path}: camera_pose.xyz")
    rpy = np.deg2rad(_floats(pose.get("rpy_deg"), 3, f"{path}: camera_pose.rpy_deg"))
    camera = None
    if doc.get("intrinsics") is not None:
        intr = doc["intrinsics"]
        if not isinstance(intr, dict):
            msg = f"{path}: intrinsics must be a mapping"
            raise CalibError(msg)
        try:
            camera = CameraModel(
                int(intr["width"]),
                int(intr["height"]),
                _floats(intr.get("K"), 9, f"{path}: intrinsics.K").reshape(3, 3),
                np.asarray(intr.get("D", []), dtype=np.float64),
                str(intr.get("distortion_model", "plumb_bob")),
                str(doc.get("camera_frame", "")),
            )
        except (KeyError, TypeError, ValueError) as err:
            msg = f"{path}: intrinsics need width, height, K (and optional D): {err}"
            raise CalibError(msg) from err
        except CalibError as err:
            msg = f"{path}: intrinsics: {err}"
            raise CalibError(msg) from err
    return Calibration(
        str(doc.get("robot_frame", "base_footprint")),
        str(doc.get("camera_frame", "camera_optical_frame")),
        camera_pose(xyz, *rpy),
        camera,
    )
