"""rerun visual debugging: what the robot saw, whom it tracks, what map it published and where
it would go, on the ``ros_time`` timeline.

Entities (``world``: the pipeline's world frame, z up):

- ``world/robot`` (Transform3D: position and heading) with ``footprint`` (the base's outline
  and an arrow along its heading, drawn once);
- ``world/camera`` (Transform3D: the optical frame) with ``image`` (Pinhole + the colour image
  as JPEG) and its ``boxes`` (detections labelled with the id of the track they fed, or their
  score when they fed none), and ``depth`` (Pinhole + depth image, by default at 1/4 of the
  resolution on every 2nd frame; in 3-D it is the depth point cloud);
- ``world/scan`` (lidar points), ``world/tracks`` and ``world/memories`` (2-σ covariance
  ellipses on the floor; ``…/body``: a standing cylinder per person, labelled with its id;
  memories grey, tentative tracks yellow), ``world/goal``, ``world/costmap`` (the published
  social cost map on the floor), ``world/path`` (the path planned with it, at most every
  ``PATH_PERIOD_S`` of the recording's time, and whenever the goal appears);
- ``map/…``: the same moment from above in 2-D, in the cost map's cells (pixel = cell, +y up):
  ``map/cost`` (the cost map, hover for a cell's value), ``map/people`` (with ids),
  ``map/goal``, ``map/robot`` and ``map/path`` (planned with the social map), as
  ``docs/replay.png`` draws them.

The algorithms never call rerun: the pipeline hands ``FrameResult``s to ``RerunSink``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from calib.records import RgbdFrame
from socialnav.pipeline import FrameResult

__all__ = ["DEPTH_EVERY", "DEPTH_MODES", "DEPTH_SCALE", "PATH_PERIOD_S", "RerunSink", "blueprint"]

#: Depth is logged on every this many frames by default (the image stays shown in between).
DEPTH_EVERY = 2
#: ... at 1/this of the camera's resolution (nearest pixel: no mixed depths at edges). Full
#: depth (``depth_every=1, depth_scale=1``) is ≈0.5 MB a frame, 5 MB/s at 10 Hz.
DEPTH_SCALE = 4
#: The ``rerun_depth`` settings: (``depth_every``, ``depth_scale``) of ``RerunSink``.
DEPTH_MODES: dict[str, tuple[int, int]] = {
    "reduced": (DEPTH_EVERY, DEPTH_SCALE),
    "full": (1, 1),
}
#: JPEG quality of the colour image.
JPEG_QUALITY = 80
#: The path is planned again at most this often on the recording's clock [s]: at a planner's
#: re-planning rate (Nav2's default behaviour tree re-plans once a second), not the camera's;
#: each plan costs 5 ms of the CPU the pipeline shares with the viewer.
PATH_PERIOD_S = 1.0
#: Radius of the robot's base drawn as its footprint (TIAGo: 54 cm across) [m].
FOOTPRINT_RADIUS = 0.27
#: Depth colours span this range [m].
DEPTH_RANGE_M = (0.4, 10.0)

_FILE_BATCH = 30  # frames whose rows a file's sink keeps and sends as columns at once
_FILE_FLUSH_S = 4.0  # a recording's rows are batched for this long at most [s] ...
_FILE_FLUSH_BYTES = 4 << 20  # ... or this many bytes

_SEEN = (40, 160, 255)
_MEMORY = (150, 150, 150)
_TENTATIVE = (255, 200, 0)
_UNMATCHED = (255, 80, 80)
_ROBOT = (31, 119, 180)
_GOAL = (230, 0, 230)
_PATH = (44, 160, 44)
_PERSON_HEIGHT = 1.7  # drawn body [m]
_BODY_RADIUS = 0.22  # drawn body [m]

_LEGEND = """\
**camera**: boxes with the id of the track they update (a score: none).
**3-D**: lidar red; people blue (tentative yellow, remembered grey) with ids; depth dots;
robot footprint blue; social cost map on the floor; goal magenta; planned path green.
**map**, from above (robot at the centre, +y up, 24 m): social cost light → dark (hover a
cell for its value), people with ids, goal, robot, path planned with the map.
"""


def _rr() -> Any:
    try:
        import rerun as rr
    except ImportError as err:  # pragma: no cover - rerun-sdk is a dependency
        msg = "rerun visualisation needs rerun-sdk: pip install 'socialnav[viz]'"
        raise ImportError(msg) from err
    return rr


def blueprint(grid_cells: int = 120) -> Any:
    """The layout the viewer opens with: camera and depth (left), the 3-D scene from above and
    behind the robot (middle), the map from above and the legend (right).

    Args:
        grid_cells: cells per side of the cost map (the 2-D map's bounds).
    """
    import rerun.blueprint as rrb

    white = rrb.Background(kind=rrb.BackgroundKind.SolidColor, color=(255, 255, 255))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(
                    name="camera: detections, track ids",
                    origin="world/camera/image",
                ),
                rrb.Spatial2DView(name="depth", origin="world/camera/depth"),
            ),
            rrb.Spatial3DView(
                name="3-D: lidar, people, footprint, social cost map",
                origin="world/robot",
                contents="/world/**",
                # in the robot's frame: the eye stays 5 m behind and 4 m above it
                eye_controls=rrb.EyeControls3D(
                    position=(-5.0, 0.0, 4.0), look_target=(3.0, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0)
                ),
            ),
            rrb.Vertical(
                rrb.Spatial2DView(
                    name="map from above: social cost, people, goal, robot, paths",
                    origin="map",
                    background=white,
                    visual_bounds=rrb.VisualBounds2D(
                        x_range=(0.0, float(grid_cells)), y_range=(0.0, float(grid_cells))
                    ),
                ),
                rrb.TextDocumentView(name="legend", origin="legend"),
                row_shares=[3.3, 1],
            ),
            column_shares=[2.8, 3.8, 3.4],
        ),
        rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"),
        rrb.TimePanel(state="collapsed", timeline="ros_time"),
    )


def _magma_r(n: int) -> np.ndarray:
    """(n, 3) uint8 colours of matplotlib's ``magma_r`` (the README figure's), light to dark."""
    from matplotlib import colormaps

    return (colormaps["magma_r"](np.linspace(0.0, 1.0, n))[:, :3] * 255).round().astype(np.uint8)


def _circle(radius: float, n: int = 33) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n)
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def _box_tracks(r: FrameResult) -> list[int | None]:
    """For each detection box, the id of the track its observation updated (None: none).

    Tracks updated this frame are paired with this frame's observations by distance (the
    tracker does not report its assignment); a box is an observation's by its coordinates.
    """
    from scipy.optimize import linear_sum_assignment

    stamp = r.frame.rgbd.stamp_ns
    out: list[int | None] = [None] * len(r.detections)
    seen = [t for t in r.tracks if t.last_seen_ns == stamp]
    if not seen or not r.observations or not len(r.detections):
        return out
    obs_xy = np.array([o.xy for o in r.observations])
    trk_xy = np.array([t.xy for t in seen])
    d = np.linalg.norm(obs_xy[:, None] - trk_xy[None], axis=2)
    rows, cols = linear_sum_assignment(d)
    boxes = r.detections.boxes
    for i, j in zip(rows, cols):
        if d[i, j] > 1.0:  # no track moved a metre towards its observation
            continue
        k = np.flatnonzero(np.all(np.abs(boxes - r.observations[i].box_xyxy) < 0.5, axis=1))
        if len(k):
            out[int(k[0])] = seen[j].id
    return out


#: A row's part: an archetype, its number of instances in the row, and its fields (each a
#: sequence of that many items).
_Part = tuple[Any, int, dict[str, Any]]


class _Rows:
    """Rows kept per entity and sent as columns (rerun's ``send_columns``): an archetype built
    for each row cost more in rerun's Python than the rest of the sink (five points: 0.34 ms a
    row logged, 0.03 ms sent with 29 other rows). Each entity's rows must have the same parts."""

    def __init__(self, rec: Any) -> None:
        self.rec = rec
        self.rows: dict[str, list[tuple[int, tuple[_Part, ...]]]] = {}

    def add(self, entity: str, stamp_ns: int, *parts: _Part) -> None:
        self.rows.setdefault(entity, []).append((stamp_ns, parts))

    def send(self) -> None:
        rr = _rr()
        for entity, rows in self.rows.items():
            stamps = np.array([stamp for stamp, _ in rows], dtype="datetime64[ns]")
            columns = []
            for i, (archetype, _, fields) in enumerate(rows[0][1]):
                lengths = [parts[i][1] for _, parts in rows]
                merged = {k: _concat([parts[i][2][k] for _, parts in rows]) for k in fields}
                columns.extend(archetype.columns(**merged).partition(lengths))
            self.rec.send_columns(
                entity, indexes=[rr.TimeColumn("ros_time", timestamp=stamps)], columns=columns
            )
        self.rows.clear()


def _concat(values: list[Any]) -> Any:
    """One field's items of several rows, in order."""
    if all(isinstance(v, np.ndarray) for v in values):
        return np.concatenate(values)
    return [x for v in values for x in v]


class RerunSink:
    """Logs each ``FrameResult`` into a rerun recording saved to ``path`` (or a live viewer).

    The default keeps a recording small: the colour image as JPEG, depth at reduced resolution
    and rate (the 24 s sample: 17.7 MB, 0.74 MB/s, an hour ≈2.7 GB; with full depth ≈5 MB/s).

    Args:
        path: the ``.rrd`` file to write; None to stream only.
        name: recording name shown in the viewer.
        spawn: start a viewer and stream to it.
        url: a running viewer to stream to (``rerun+http://HOST:9876/proxy``; a laptop's
            viewer watching the robot), as well as or instead of the file.
        depth_every: log depth on every this many frames (1: all); more saves space, the depth
            panel and point cloud then update less often.
        depth_scale: log depth at 1/this of the resolution (1: full); the point cloud thins by
            its square. Full depth, ``depth_every=1, depth_scale=1``, is ≈5 MB/s.
        jpeg_quality: of the colour image when it must be encoded (1..100); a camera's JPEG
            (a CompressedImage) is logged as it came.

    Raises:
        ValueError: ``depth_every`` or ``depth_scale`` below 1, or a bad ``jpeg_quality``.
    """

    def __init__(
        self,
        path: Path | None,
        name: str = "socialnav",
        spawn: bool = False,
        url: str | None = None,
        *,
        depth_every: int = DEPTH_EVERY,
        depth_scale: int = DEPTH_SCALE,
        jpeg_quality: int = JPEG_QUALITY,
    ) -> None:
        for key, value, low, high in (
            ("depth_every", depth_every, 1, None),
            ("depth_scale", depth_scale, 1, None),
            ("jpeg_quality", jpeg_quality, 1, 100),
        ):
            if int(value) != value or value < low or (high is not None and value > high):
                span = f"{low}..{high}" if high is not None else f"≥ {low}"
                msg = f"RerunSink: {key} must be an integer {span}, got {value!r}"
                raise ValueError(msg)
        rr = _rr()
        self.rr = rr
        self.depth_every, self.depth_scale = int(depth_every), int(depth_scale)
        self.jpeg_quality = int(jpeg_quality)
        self.path = Path(path) if path is not None else None
        live = spawn or url is not None
        # a file alone: rows batched into chunks of many frames (each chunk carries its own
        # schema: one per entity and frame was a third of the file); a viewer: shown at once
        self.rec = rr.RecordingStream(
            "socialnav",
            recording_id=name,
            batcher_config=None
            if live
            else rr.ChunkBatcherConfig(flush_tick=_FILE_FLUSH_S, flush_num_bytes=_FILE_FLUSH_BYTES),
        )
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
        self._colours = _magma_r(101)  # of the cost values 0..100
        self.rec.send_blueprint(blueprint())
        self._log_static()
        self.frames = 0
        # a viewer shows each frame as it comes; a file takes rows in batches
        self.batch = 1 if live else _FILE_BATCH
        self.rows = _Rows(self.rec)
        self._planned_ns: int | None = None  # when the path shown was planned (None: no goal)

    def _log_static(self) -> None:
        rr, rec = self.rr, self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ring = _circle(FOOTPRINT_RADIUS)
        rec.log(
            "world/robot/footprint",
            rr.LineStrips3D(
                [np.column_stack([ring, np.full(len(ring), 0.02)])],
                colors=_ROBOT,
                radii=0.02,
            ),
            rr.Arrows3D(
                origins=[[0.0, 0.0, 0.02]],
                vectors=[[FOOTPRINT_RADIUS + 0.25, 0.0, 0.0]],
                colors=_ROBOT,
                radii=0.025,
                labels=["robot"],
                show_labels=False,
            ),
            static=True,
        )
        colours = self._colours
        rec.log(
            "map/cost",
            rr.AnnotationContext(
                [
                    rr.AnnotationInfo(id=v, label=f"social cost {v}/100", color=tuple(colours[v]))
                    for v in range(101)
                ]
            ),
            static=True,
        )
        rec.log("legend", rr.TextDocument(_LEGEND, media_type="text/markdown"), static=True)

    def __call__(self, r: FrameResult) -> None:
        stamp = r.frame.rgbd.stamp_ns
        row = self.rows.add
        rr = self.rr
        yaw = r.robot_yaw  # the base's heading, whichever way the head pans
        row(
            "world/robot",
            stamp,
            (
                rr.Transform3D,
                1,
                {
                    "translation": [[r.robot_xy[0], r.robot_xy[1], 0.0]],
                    "quaternion": [[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]],
                },
            ),
        )
        pose = r.world_from_camera
        row(
            "world/camera",
            stamp,
            (rr.Transform3D, 1, {"translation": [pose.translation], "mat3x3": [pose.rotation]}),
        )
        self._log_camera(r)
        if r.frame.scan is not None and r.scan_pose is not None:
            s = r.frame.scan
            ok = s.valid
            a, d = s.angles[ok], s.ranges[ok]
            local = np.column_stack([d * np.cos(a), d * np.sin(a), np.zeros(len(d))])
            row(
                "world/scan",
                stamp,
                (rr.Points3D, len(d), {"positions": r.scan_pose.apply(local)}),
                (rr.Points3D, 1, {"colors": [(255, 60, 60)], "radii": [0.03]}),
            )
        self._log_tracks(r)
        goal = [] if r.goal_xy is None else [[r.goal_xy[0], r.goal_xy[1], 0.05]]
        row(
            "world/goal",
            stamp,
            (
                rr.Points3D,
                len(goal),
                {"positions": np.reshape(goal, (-1, 3)), "labels": ["goal"] * len(goal)},
            ),
            (rr.Points3D, 1, {"colors": [_GOAL], "radii": [0.15]}),
        )
        if r.costmap is not None:
            self._log_costmap(r, yaw)
        self.frames += 1
        if self.frames % self.batch == 0:
            self.rows.send()

    def _image(self, rgbd: RgbdFrame) -> bytes:
        """The colour image as JPEG: the camera's own bytes when it sent JPEG, else encoded."""
        import cv2

        if rgbd.rgb_jpeg is not None:
            return rgbd.rgb_jpeg
        # OpenCV's encoder (libjpeg-turbo): half the time of rerun's own (PIL)
        bgr = cv2.cvtColor(np.ascontiguousarray(rgbd.rgb), cv2.COLOR_RGB2BGR)
        _, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        return jpeg.tobytes()

    def _pinhole(self, k: np.ndarray, width: int, height: int) -> tuple[Any, int, dict[str, Any]]:
        return (
            self.rr.Pinhole,
            1,
            {
                "image_from_camera": [k],
                "resolution": [[float(width), float(height)]],
                "camera_xyz": [self.rr.ViewCoordinates.RDF],
                "image_plane_distance": [0.5],
            },
        )

    def _log_camera(self, r: FrameResult) -> None:
        rr, row = self.rr, self.rows.add
        stamp = r.frame.rgbd.stamp_ns
        cam = r.frame.rgbd.camera
        # the image and its pinhole in one row: one row per frame on world/camera/image
        row(
            "world/camera/image",
            stamp,
            self._pinhole(np.asarray(cam.K, dtype=np.float64), cam.width, cam.height),
            (
                rr.EncodedImage,
                1,
                {"blob": [self._image(r.frame.rgbd)], "media_type": ["image/jpeg"]},
            ),
        )
        det = r.detections
        ids = _box_tracks(r)
        by_id = {t.id: t for t in r.tracks}
        colours = [
            _UNMATCHED if i is None else (_SEEN if by_id[i].state == "confirmed" else _TENTATIVE)
            for i in ids
        ]
        boxes = np.asarray(det.boxes, dtype=np.float64).reshape(-1, 4)
        row(
            "world/camera/image/boxes",
            stamp,
            (
                rr.Boxes2D,
                len(boxes),
                {
                    "centers": (boxes[:, :2] + boxes[:, 2:]) / 2,
                    "half_sizes": (boxes[:, 2:] - boxes[:, :2]) / 2,
                    "labels": [
                        f"{s:.2f}" if i is None else f"{i}" for i, s in zip(ids, det.scores)
                    ],
                    "colors": np.array(colours, np.uint8).reshape(-1, 3),
                },
            ),
            (rr.Boxes2D, 1, {"radii": [1.5]}),
        )
        if self.frames % self.depth_every == 0:
            s = self.depth_scale
            depth = r.frame.rgbd.depth[::s, ::s]
            k = np.array(cam.K, dtype=np.float64)
            k[:2] /= s  # pixel u' of the thinned image is pixel s·u' of the full one
            mm = np.nan_to_num(depth * 1000.0, nan=0.0).clip(0, 65535).astype(np.uint16)
            fmt = rr.components.ImageFormat(
                width=depth.shape[1], height=depth.shape[0], channel_datatype="U16"
            )
            row(
                "world/camera/depth",
                stamp,
                self._pinhole(k, depth.shape[1], depth.shape[0]),
                (
                    rr.DepthImage,
                    1,
                    {
                        "buffer": [mm.tobytes()],
                        "format": [fmt],
                        "meter": [1000.0],
                        "colormap": ["turbo"],
                        "depth_range": [[1000.0 * DEPTH_RANGE_M[0], 1000.0 * DEPTH_RANGE_M[1]]],
                        # in 3-D: dots, not a wall in front of everything
                        "point_fill_ratio": [0.3],
                    },
                ),
            )

    def _log_tracks(self, r: FrameResult) -> None:
        rr, row = self.rr, self.rows.add
        stamp = r.frame.rgbd.stamp_ns
        for name, states, colour in (
            ("world/tracks", ("confirmed", "tentative"), None),
            ("world/memories", ("memory",), _MEMORY),
        ):
            ts = [t for t in r.tracks if t.state in states]
            halves, quats = [], []
            for t in ts:
                w, v = np.linalg.eigh(t.cov)
                halves.append([2 * np.sqrt(max(w[1], 1e-6)), 2 * np.sqrt(max(w[0], 1e-6)), 0.01])
                yaw = float(np.arctan2(v[1, 1], v[0, 1]))
                quats.append([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
            colours = np.array(
                [colour or (_SEEN if t.state == "confirmed" else _TENTATIVE) for t in ts], np.uint8
            ).reshape(-1, 3)
            xy = np.array([t.xy for t in ts], dtype=np.float64).reshape(-1, 2)
            row(
                name,
                stamp,
                (
                    rr.Ellipsoids3D,
                    len(ts),
                    {
                        "centers": np.column_stack([xy, np.full(len(ts), 0.02)]),
                        "half_sizes": np.reshape(halves, (-1, 3)),
                        "quaternions": np.reshape(quats, (-1, 4)),
                        "colors": colours,
                    },
                ),
                (rr.Ellipsoids3D, 1, {"fill_mode": ["solid"]}),
            )
            row(
                f"{name}/body",
                stamp,
                (
                    rr.Cylinders3D,
                    len(ts),
                    {
                        "centers": np.column_stack([xy, np.full(len(ts), _PERSON_HEIGHT / 2)]),
                        "lengths": np.full(len(ts), _PERSON_HEIGHT),
                        "radii": np.full(len(ts), _BODY_RADIUS),
                        "colors": colours,
                        "labels": [f"{t.id}" for t in ts],
                    },
                ),
                # see-through: the map and lidar stay visible
                (rr.Cylinders3D, 1, {"fill_mode": ["majorwireframe"], "line_radii": [0.015]}),
            )

    def _path(self, r: FrameResult) -> np.ndarray | None:
        """The path planned with the social map, in the world frame [m] (None: no goal, or no
        path)."""
        from costmap.evaluate import plan_scene
        from costmap.scenes import Scene

        c = r.costmap
        if r.goal_xy is None or c is None:
            return None
        try:
            path = plan_scene(c.cost, Scene(r.people - r.robot_xy, r.goal_xy - r.robot_xy))
        except ValueError:
            return None
        return None if path is None else path + r.robot_xy

    def _log_costmap(self, r: FrameResult, yaw: float) -> None:
        rr, row = self.rr, self.rows.add
        stamp = r.frame.rgbd.stamp_ns
        c = r.costmap
        n_rows, n_cols = c.cost.shape
        values = c.to_occupancy_values().reshape(c.cost.shape).clip(0, 100).astype(np.uint8)
        # on the floor: nothing where there is no cost, so the floor and lidar show through
        # (the viewer draws a grid map's first image row at the far edge: rows go down)
        rgba = np.empty((n_rows, n_cols, 4), np.uint8)
        rgba[..., :3] = self._colours[values[::-1]]
        rgba[..., 3] = np.where(values[::-1] < 2, 0, 220)
        row(
            "world/costmap",
            stamp,
            (
                rr.GridMap,
                1,
                {
                    "data": [rgba.tobytes()],
                    "format": [
                        rr.components.ImageFormat(
                            width=n_cols, height=n_rows, color_model="RGBA", channel_datatype="U8"
                        )
                    ],
                    "cell_size": [c.resolution],
                    "translation": [[c.origin_xy[0], c.origin_xy[1], 0.005]],
                },
            ),
        )

        # from above, in cells: u = (x - x0) / res, v = rows - (y - y0) / res (+y up)
        def cells(xy: np.ndarray) -> np.ndarray:
            xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
            return np.column_stack(
                [
                    (xy[:, 0] - c.origin_xy[0]) / c.resolution,
                    n_rows - (xy[:, 1] - c.origin_xy[1]) / c.resolution,
                ]
            )

        row(
            "map/cost",
            stamp,
            (
                rr.SegmentationImage,
                1,
                {
                    "buffer": [np.ascontiguousarray(values[::-1]).tobytes()],
                    "format": [
                        rr.components.ImageFormat(
                            width=n_cols, height=n_rows, color_model="L", channel_datatype="U8"
                        )
                    ],
                    "opacity": [1.0],
                    "draw_order": [0.0],
                },
            ),
        )
        shown = [t for t in r.tracks if t.state in ("confirmed", "memory")]
        row(
            "map/people",
            stamp,
            (
                rr.Points2D,
                len(shown),
                {
                    "positions": cells(np.array([t.xy for t in shown]).reshape(-1, 2)),
                    "colors": np.array(
                        [_SEEN if t.state == "confirmed" else _MEMORY for t in shown], np.uint8
                    ).reshape(-1, 3),
                    "labels": [f"{t.id}" for t in shown],
                },
            ),
            (rr.Points2D, 1, {"radii": [1.4], "draw_order": [30.0]}),
        )
        goal = np.zeros((0, 2)) if r.goal_xy is None else cells(r.goal_xy)
        row(
            "map/goal",
            stamp,
            (rr.Points2D, len(goal), {"positions": goal, "labels": ["goal"] * len(goal)}),
            (rr.Points2D, 1, {"colors": [_GOAL], "radii": [2.0], "draw_order": [31.0]}),
        )
        ring = _circle(FOOTPRINT_RADIUS * 2.5) + r.robot_xy  # drawn larger to be seen
        tip = r.robot_xy + 1.4 * np.array([math.cos(yaw), math.sin(yaw)])
        row(
            "map/robot",
            stamp,
            (
                rr.LineStrips2D,
                2,
                {
                    "strips": [cells(ring), cells(np.vstack([r.robot_xy, tip]))],
                    "labels": ["robot", ""],
                },
            ),
            (rr.LineStrips2D, 1, {"colors": [_ROBOT], "radii": [0.35], "draw_order": [32.0]}),
        )
        if r.goal_xy is None:
            self._planned_ns = None  # the goal's return is planned at once
        elif self._planned_ns is not None and 0 <= stamp - self._planned_ns < PATH_PERIOD_S * 1e9:
            return  # the path planned last stays shown
        else:
            self._planned_ns = stamp
        social = self._path(r)
        strips = [] if social is None else [social]
        row(
            "world/path",
            stamp,
            (
                rr.LineStrips3D,
                len(strips),
                {"strips": [np.column_stack([p, np.full(len(p), 0.05)]) for p in strips]},
            ),
            (rr.LineStrips3D, 1, {"colors": [_PATH], "radii": [0.04]}),
        )
        row(
            "map/path",
            stamp,
            (rr.LineStrips2D, len(strips), {"strips": [cells(p) for p in strips]}),
            (rr.LineStrips2D, 1, {"colors": [_PATH], "radii": [0.45], "draw_order": [20.0]}),
        )

    def close(self) -> None:
        """Send the rows kept, flush and move the recording into place."""
        self.rows.send()
        self.rec.flush()
        if self.path is not None:
            self.rec.disconnect()
            self.tmp.replace(self.path)
