"""rerun visual debugging: everything the pipeline knows, on the ``ros_time`` timeline.

Entities (world frame = the pipeline's world frame):

- ``world/robot`` (Transform3D), ``world/camera`` (Transform3D + Pinhole) with ``image``,
  ``depth`` and ``detections`` (YOLO boxes with scores);
- ``world/scan`` (lidar points), ``world/tracks`` (seen tracks with ids and 2-σ covariance
  ellipsoids), ``world/memories`` (remembered people, drawn grey), ``world/goal``,
  ``world/costmap`` (the social cost map on the floor, RViz costmap colours),
  ``world/path`` (the path planned with the social map);
- ``costmap`` (the same map as a 2-D image, for the 2-D view).

The algorithms never call rerun: the pipeline hands ``FrameResult``s to ``RerunSink``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from socialnav.pipeline import FrameResult

__all__ = ["RerunSink", "blueprint"]

_SEEN = (40, 160, 255)
_MEMORY = (150, 150, 150)
_TENTATIVE = (255, 200, 0)


def _rr() -> Any:
    try:
        import rerun as rr
    except ImportError as err:  # pragma: no cover - rerun-sdk is a dependency
        msg = "rerun visualisation needs rerun-sdk: pip install 'socialnav[viz]'"
        raise ImportError(msg) from err
    return rr


def blueprint() -> Any:
    """The layout the viewer opens with: 3-D scene, camera, and the cost map in 2-D."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="world"),
            rrb.Vertical(
                rrb.Spatial2DView(name="camera", origin="world/camera"),
                rrb.Spatial2DView(name="social cost map", origin="costmap"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _cost_colours(cost: np.ndarray) -> np.ndarray:
    """RViz costmap-like colours (n, 4) uint8: blue (low) → red (high), purple for obstacles."""
    c = np.clip(np.asarray(cost, dtype=np.float64), 0.0, 1.0)
    rgba = np.column_stack([255 * c, 40 * np.ones_like(c), 255 * (1 - c), 90 + 150 * c])
    rgba[c >= 0.5] = [180, 0, 200, 230]
    return rgba.astype(np.uint8)


class RerunSink:
    """Logs each ``FrameResult`` into a rerun recording saved to ``path`` (or a live viewer).

    Args:
        path: the ``.rrd`` file to write; None to stream only.
        name: recording name shown in the viewer.
        spawn: start a viewer and stream to it.
        url: a running viewer to stream to (``rerun+http://HOST:9876/proxy``; a laptop's
            viewer watching the robot), as well as or instead of the file.
    """

    def __init__(
        self,
        path: Path | None,
        name: str = "socialnav",
        spawn: bool = False,
        url: str | None = None,
    ) -> None:
        rr = _rr()
        self.rr = rr
        self.path = Path(path) if path is not None else None
        self.rec = rr.RecordingStream("socialnav", recording_id=name)
        sinks = []
        if spawn:
            self.rec.spawn()
        if url is not None:
            sinks.append(rr.GrpcSink(url))
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.tmp = self.path.with_name(f".{self.path.name}.partial")
            sinks.append(rr.FileSink(str(self.tmp)))
        if sinks:
            self.rec.set_sinks(*sinks)
        self.rec.send_blueprint(blueprint())
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.frames = 0

    def __call__(self, r: FrameResult) -> None:
        rr, rec = self.rr, self.rec
        stamp = r.frame.rgbd.stamp_ns
        rec.set_time("ros_time", timestamp=np.datetime64(stamp, "ns"))
        cam = r.frame.rgbd.camera
        pose = r.world_from_camera
        rec.log(
            "world/robot",
            rr.Transform3D(translation=[r.robot_xy[0], r.robot_xy[1], 0.0]),
        )
        rec.log(
            "world/camera",
            rr.Transform3D(translation=pose.translation, mat3x3=pose.rotation),
        )
        rec.log(
            "world/camera",
            rr.Pinhole(
                image_from_camera=cam.K,
                width=cam.width,
                height=cam.height,
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.5,
            ),
        )
        rec.log("world/camera/image", rr.Image(r.frame.rgbd.rgb).compress(jpeg_quality=80))
        mm = np.nan_to_num(r.frame.rgbd.depth * 1000.0, nan=0.0).clip(0, 65535).astype(np.uint16)
        rec.log("world/camera/depth", rr.DepthImage(mm, meter=1000.0, colormap="turbo"))
        det = r.detections
        rec.log(
            "world/camera/detections",
            rr.Boxes2D(
                array=det.boxes,
                array_format=rr.Box2DFormat.XYXY,
                labels=[f"person {s:.2f}" for s in det.scores],
                colors=[(255, 80, 80)] * len(det),
            ),
        )
        if r.frame.scan is not None and r.scan_pose is not None:
            s = r.frame.scan
            ok = s.valid
            a, d = s.angles[ok], s.ranges[ok]
            local = np.column_stack([d * np.cos(a), d * np.sin(a), np.zeros(len(d))])
            rec.log(
                "world/scan",
                rr.Points3D(r.scan_pose.apply(local), colors=(255, 60, 60), radii=0.02),
            )
        self._log_tracks(r)
        if r.goal_xy is not None:
            rec.log(
                "world/goal",
                rr.Points3D([[r.goal_xy[0], r.goal_xy[1], 0.0]], colors=(255, 0, 255), radii=0.12),
            )
        if r.costmap is not None:
            self._log_costmap(r)
        self.frames += 1

    def _log_tracks(self, r: FrameResult) -> None:
        rr, rec = self.rr, self.rec
        for name, states, colour in (
            ("world/tracks", ("confirmed", "tentative"), None),
            ("world/memories", ("memory",), _MEMORY),
        ):
            ts = [t for t in r.tracks if t.state in states]
            centres = [[t.xy[0], t.xy[1], 0.05] for t in ts]
            halves = []
            for t in ts:
                w, _ = np.linalg.eigh(t.cov)
                halves.append([2 * np.sqrt(max(w[1], 1e-6)), 2 * np.sqrt(max(w[0], 1e-6)), 0.02])
            quats = []
            for t in ts:
                w, v = np.linalg.eigh(t.cov)
                yaw = float(np.arctan2(v[1, 1], v[0, 1]))
                quats.append([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
            colours = [colour or (_SEEN if t.state == "confirmed" else _TENTATIVE) for t in ts]
            rec.log(
                name,
                rr.Ellipsoids3D(
                    centers=centres or np.zeros((0, 3)),
                    half_sizes=halves or np.zeros((0, 3)),
                    quaternions=quats or np.zeros((0, 4)),
                    colors=colours or None,
                    labels=[f"{t.id}" for t in ts],
                    fill_mode="solid",
                ),
            )

    def _log_costmap(self, r: FrameResult) -> None:
        rr, rec = self.rr, self.rec
        c = r.costmap
        values = c.to_occupancy_values().reshape(c.cost.shape)
        # on the floor: one coloured quad per cell with some cost
        rows, cols = np.nonzero(c.cost >= 0.02)
        x0 = c.origin_xy[0] + cols * c.resolution
        y0 = c.origin_xy[1] + rows * c.resolution
        q = c.resolution
        corners = np.stack(
            [
                np.column_stack([x0, y0]),
                np.column_stack([x0 + q, y0]),
                np.column_stack([x0 + q, y0 + q]),
                np.column_stack([x0, y0 + q]),
            ],
            axis=1,
        ).reshape(-1, 2)
        verts = np.column_stack([corners, np.full(len(corners), 0.01)])
        k = 4 * np.arange(len(rows))[:, None]
        tris = np.vstack([k + np.array([0, 1, 2]), k + np.array([0, 2, 3])])
        colours = np.repeat(_cost_colours(c.cost[rows, cols]), 4, axis=0)
        rec.log(
            "world/costmap",
            rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colours),
        )
        # in 2-D: image rows go down, grid rows go up (+y)
        rec.log(
            "costmap",
            rr.DepthImage(
                values[::-1].astype(np.uint8), colormap="RvizCostmap", depth_range=(0.0, 100.0)
            ),
        )
        from costmap.evaluate import plan_scene
        from costmap.scenes import Scene

        people = np.array([t.xy for t in r.tracks if t.state in ("confirmed", "memory")]).reshape(
            -1, 2
        )
        if r.goal_xy is not None:
            try:
                path = plan_scene(c.cost, Scene(people - r.robot_xy, r.goal_xy - r.robot_xy))
            except ValueError:
                path = None
            if path is not None:
                pts = np.column_stack([path + r.robot_xy, np.full(len(path), 0.05)])
                rec.log("world/path", rr.LineStrips3D([pts], colors=(0, 200, 0), radii=0.03))

    def close(self) -> None:
        """Flush and move the recording into place."""
        self.rec.flush()
        if self.path is not None:
            self.rec.disconnect()
            self.tmp.replace(self.path)
