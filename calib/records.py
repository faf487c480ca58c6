"""Records at the boundaries bags → perception → tracking (docs/architecture.md).

They live in ``calib`` because every stage may import it and nothing else they share.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calib.camera import CameraModel
from calib.errors import CalibError

__all__ = ["JPEG_MAGIC", "PersonObservation", "RgbdFrame", "Scan"]

#: The first bytes of every JPEG file (SOI marker and the next marker's 0xFF).
JPEG_MAGIC = b"\xff\xd8\xff"


@dataclass(frozen=True)
class RgbdFrame:
    """One registered colour + depth image pair.

    Attributes:
        stamp_ns: the colour image's header stamp [ns].
        rgb: (H, W, 3) uint8, RGB order.
        depth: (H, W) float32 [m], NaN where invalid, registered to ``rgb``.
        camera: intrinsics of the colour camera (its ``frame_id`` is the optical frame).
        rgb_jpeg: the colour image as it arrived when that was a JPEG (a CompressedImage),
            ``rgb`` decoded from it; None otherwise. The viewer logs it as it is.
    """

    stamp_ns: int
    rgb: np.ndarray
    depth: np.ndarray
    camera: CameraModel
    rgb_jpeg: bytes | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.rgb_jpeg is not None and not self.rgb_jpeg.startswith(JPEG_MAGIC):
            msg = f"rgb_jpeg: not a JPEG (starts with {self.rgb_jpeg[:3]!r})"
            raise CalibError(msg)
        h, w = self.camera.height, self.camera.width
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            msg = f"rgb: expected uint8 shape ({h}, {w}, 3), got {self.rgb.dtype} {self.rgb.shape}"
            raise CalibError(msg)
        if self.depth.shape != (h, w) or self.depth.dtype != np.float32:
            got = f"{self.depth.dtype} {self.depth.shape}"
            msg = f"depth: expected float32 shape ({h}, {w}), got {got}"
            raise CalibError(msg)


@dataclass(frozen=True)
class Scan:
    """A planar laser scan.

    Attributes:
        stamp_ns: header stamp [ns].
        frame_id: the scanner's frame.
        angle_min: angle of the first ray [rad].
        angle_increment: angle between rays [rad].
        ranges: (N,) float32 [m]; NaN, inf or values outside [range_min, range_max] mean no return.
        range_min, range_max: valid range [m].
    """

    stamp_ns: int
    frame_id: str
    angle_min: float
    angle_increment: float
    ranges: np.ndarray
    range_min: float
    range_max: float

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges, dtype=np.float32)
        if r.ndim != 1:
            msg = f"ranges: expected shape (N,), got {r.shape}"
            raise CalibError(msg)
        if self.angle_increment == 0 or not np.isfinite(self.angle_increment):
            msg = f"angle_increment must be finite and non-zero, got {self.angle_increment}"
            raise CalibError(msg)
        object.__setattr__(self, "ranges", r)

    @classmethod
    def empty(cls, stamp_ns: int = 0, frame_id: str = "") -> Scan:
        return cls(stamp_ns, frame_id, 0.0, 1.0, np.zeros(0, np.float32), 0.0, 0.0)

    @property
    def angles(self) -> np.ndarray:
        """(N,) angle of each ray [rad]."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    @property
    def valid(self) -> np.ndarray:
        """(N,) which rays returned a hit within [range_min, range_max]."""
        r = self.ranges
        return np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)


@dataclass(frozen=True)
class PersonObservation:
    """Where one detected person stands, in the world frame.

    Attributes:
        stamp_ns: stamp of the image they were seen in [ns].
        xy: (2,) floor position [m] in the world frame.
        cov: (2, 2) covariance of ``xy`` [m²].
        score: detector confidence in [0, 1].
        box_xyxy: (4,) the detection box (x1, y1, x2, y2) [px].
    """

    stamp_ns: int
    xy: np.ndarray
    cov: np.ndarray
    score: float = 1.0
    box_xyxy: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        for name, shape in (("xy", (2,)), ("cov", (2, 2)), ("box_xyxy", (4,))):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != shape:
                msg = f"{name}: expected shape {shape}, got {a.shape}"
                raise CalibError(msg)
            if not np.all(np.isfinite(a)):
                msg = f"{name}: not finite: {a.tolist()}"
                raise CalibError(msg)
            object.__setattr__(self, name, a)
        (a, b), (c, d) = self.cov.tolist()
        # symmetric as np.allclose has it, and positive definite (both eigenvalues > 0:
        # a > 0 and a positive determinant), in scalars: an observation per box and frame
        if abs(b - c) > 1e-8 + 1e-5 * abs(c) or not (a > 0 and a * d - b * c > 0):
            msg = f"cov: not symmetric positive definite: {self.cov.tolist()}"
            raise CalibError(msg)
