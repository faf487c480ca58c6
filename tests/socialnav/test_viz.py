"""The rerun recording, read back with the SDK."""

from collections import Counter

import numpy as np
import pytest

from bags.frames import SensorFrame
from calib.camera import CameraModel
from calib.records import PersonObservation, RgbdFrame
from calib.transform import Transform, rpy_to_matrix
from costmap.grid import GRID, SocialCostmap
from costmap.model import load_model
from perception.detector import Detections
from perception.localize import LocalizeConfig
from socialnav.config import Config
from socialnav.pipeline import FrameResult
from socialnav.replay.recording import replay_recording
from socialnav.viz.rerun_sink import DEPTH_EVERY, DEPTH_SCALE, PATH_PERIOD_S, RerunSink, blueprint
from tests.bags.conftest import write_recording
from tests.helpers import OnePerson
from tracking.tracker import Track

SEC = 1_000_000_000


def _read(rrd):
    """entity → list of (row's columns) for the chunks in ``rrd``, rows in time order."""
    from rerun.chunk import RrdReader

    rows: dict[str, list[dict]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        rb = chunk.to_record_batch()
        cols = {
            n: (rb.column(n).cast("int64") if n == "ros_time" else rb.column(n)).to_pylist()
            for n in rb.schema.names
            if ":" in n or n == "ros_time"  # components, and the time as ns
        }
        for i in range(chunk.num_rows):
            rows.setdefault(chunk.entity_path, []).append({n: v[i] for n, v in cols.items()})
    for v in rows.values():
        v.sort(key=lambda row: row.get("ros_time") or 0)
    return rows


def test_rerun_recording_has_the_entities_on_ros_time(tmp_path):
    from rerun.chunk import RrdReader

    bag = write_recording(tmp_path / "rec", "mcap", n=5)
    rrd = tmp_path / "replay.rrd"
    sink = RerunSink(rrd, "test")
    cfg = Config(localize=LocalizeConfig(min_valid=4))
    replay_recording(
        [bag], tmp_path / "out", OnePerson(), load_model(), cfg, progress=False, sink=sink
    )
    sink.close()
    assert rrd.is_file() and not (tmp_path / ".replay.rrd.partial").exists()
    rows: Counter[str] = Counter()
    timelines = set()
    for chunk in RrdReader(rrd).stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
        if not chunk.is_static:
            timelines.update(chunk.timeline_names)
    assert "ros_time" in timelines
    for entity in (
        "/world/robot",
        "/world/camera",
        "/world/camera/image",
        "/world/camera/image/boxes",
        "/world/tracks",
        "/world/tracks/body",
        "/world/memories",
        "/world/costmap",
        "/world/goal",
        "/map/cost",
        "/map/people",
        "/map/robot",
        "/map/goal",
    ):
        assert rows[entity] >= 3, entity  # one row per frame (the goal arrives at frame 2)
    assert rows["/world/camera/image"] == 5 and rows["/world/costmap"] == 5
    assert rows["/world/camera/depth"] == len(range(0, 5, DEPTH_EVERY))
    assert rows["/world/robot/footprint"] == 1  # static, in the robot's frame
    assert rows["/world/scan"] == 0  # its frame ("laser") is not in this recording's TF
    got = _read(rrd)
    image = got["/world/camera/image"][0]
    assert image["EncodedImage:media_type"] == ["image/jpeg"] and "Image:buffer" not in image
    assert image["Pinhole:resolution"] == [[8.0, 6.0]]
    depth = got["/world/camera/depth"][0]
    fmt = depth["DepthImage:format"][0]
    assert (fmt["width"], fmt["height"]) == (-(-8 // DEPTH_SCALE), -(-6 // DEPTH_SCALE))
    assert depth["Pinhole:resolution"] == [[fmt["width"], fmt["height"]]]


# --------------------------------------------------------------------------- hand-made frames

CAM = CameraModel(
    64, 48, np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]), [], "none", "cam"
)


def _track(id_, xy, state="confirmed", seen_ns=0):
    return Track(id_, np.asarray(xy, float), np.zeros(2), 0.04 * np.eye(2), state, seen_ns)


def _result(k, robot_xy=(1.0, 2.0), yaw=0.5, goal=(4.0, 2.0), pan=0.0):
    """Frame k: two boxes, one of which fed track 7 (seen now); a memory; a cost map. The robot
    heads ``yaw``, its head turned ``pan`` from that."""
    ns = 5 * SEC + k * SEC // 10
    rng = np.random.default_rng(k)
    rgb = rng.integers(0, 255, (CAM.height, CAM.width, 3), dtype=np.uint8)
    depth = np.full((CAM.height, CAM.width), 2.0 + k, np.float32)
    robot_xy = np.asarray(robot_xy, float)
    # the camera 1 m up, looking along the robot's heading
    optical = rpy_to_matrix(-np.pi / 2, 0.0, -np.pi / 2)
    pose = Transform(rpy_to_matrix(0.0, 0.0, yaw + pan) @ optical, np.array([*robot_xy, 1.0]))
    boxes = np.array([[10.0, 5.0, 20.0, 40.0], [40.0, 8.0, 50.0, 30.0]])
    det = Detections(boxes, np.array([0.9, 0.4]))
    seen_xy = robot_xy + np.array([2.0, 0.0])
    obs = [PersonObservation(ns, seen_xy + np.array([0.05, 0.0]), 0.04 * np.eye(2), 0.9, boxes[0])]
    memory_xy = robot_xy + np.array([0.0, -3.0])
    tracks = [_track(7, seen_xy, seen_ns=ns), _track(3, memory_xy, "memory", 1)]
    cost = np.zeros((GRID.size, GRID.size), np.float32)
    cost[60:64, 70:74] = 0.8  # 2 m along +x of the robot: around track 7
    costmap = SocialCostmap(ns, "odom", robot_xy - GRID.extent / 2, GRID.resolution, cost)
    return FrameResult(
        SensorFrame(RgbdFrame(ns, rgb, depth, CAM), None, None),
        pose,
        robot_xy,
        yaw,
        det,
        obs,
        tracks,
        np.array([t.xy for t in tracks]),
        costmap,
        None if goal is None else np.asarray(goal, float),
        None,
    )


def test_boxes_carry_track_ids_and_the_map_is_in_cells(tmp_path):
    rrd = tmp_path / "r.rrd"
    sink = RerunSink(rrd)
    sink(_result(0))
    sink.close()
    got = _read(rrd)
    boxes = got["/world/camera/image/boxes"][0]
    assert boxes["Boxes2D:labels"] == ["7", "0.40"]  # the id of the track it fed; a score
    # the map from above in cells, +y up: the robot at the centre, track 7 2 m along +x
    people = got["/map/people"][0]
    assert people["Points2D:labels"] == ["7", "3"]
    np.testing.assert_allclose(people["Points2D:positions"], [[70.0, 60.0], [60.0, 75.0]])
    goal = got["/map/goal"][0]["Points2D:positions"]
    np.testing.assert_allclose(goal, [[75.0, 60.0]])
    cost = got["/map/cost"]
    fmt = next(r for r in cost if "SegmentationImage:format" in r)["SegmentationImage:format"][0]
    assert (fmt["width"], fmt["height"]) == (GRID.size, GRID.size)
    classes = next(r for r in cost if "AnnotationContext:context" in r)
    assert len(classes["AnnotationContext:context"][0]) == 101  # hover: the cost of a cell
    # the robot turned by its heading
    robot = got["/world/robot"][0]
    np.testing.assert_allclose(robot["Transform3D:translation"], [[1.0, 2.0, 0.0]])
    np.testing.assert_allclose(
        robot["Transform3D:quaternion"], [[0.0, 0.0, np.sin(0.25), np.cos(0.25)]], atol=1e-6
    )
    # on the floor: the grid's corner at its origin, image rows going down (+y first, as the
    # viewer draws them; seen in scripts/rerun_screenshots.py), nothing where the cost is 0
    floor = got["/world/costmap"][0]
    np.testing.assert_allclose(floor["GridMap:translation"][0][:2], [1.0 - 12.0, 2.0 - 12.0])
    rgba = np.frombuffer(bytes(floor["GridMap:data"][0]), np.uint8).reshape(120, 120, 4)
    rows, cols = np.nonzero(rgba[..., 3])
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (120 - 64, 120 - 61, 70, 73)
    assert got["/world/tracks/body"][0]["Cylinders3D:labels"] == ["7"]
    assert got["/world/memories/body"][0]["Cylinders3D:labels"] == ["3"]
    assert len(got["/world/path"][0]["LineStrips3D:strips"]) == 1
    assert len(got["/map/path"][0]["LineStrips2D:strips"]) == 1


def test_the_robot_heads_as_its_base_when_the_head_pans(tmp_path):
    rrd = tmp_path / "r.rrd"
    sink = RerunSink(rrd)
    sink(_result(0, yaw=0.5, pan=-0.9))  # the camera looks 0.4 rad to the right of +x
    sink.close()
    got = _read(rrd)
    robot = got["/world/robot"][0]
    np.testing.assert_allclose(
        robot["Transform3D:quaternion"], [[0.0, 0.0, np.sin(0.25), np.cos(0.25)]], atol=1e-6
    )
    # the heading line on the map from above (cells, +y up): from the robot's cell 1.4 m along
    # 0.5 rad, i.e. 7 cells
    _, line = got["/map/robot"][0]["LineStrips2D:strips"]
    tip = [60.0 + 7.0 * np.cos(0.5), 60.0 - 7.0 * np.sin(0.5)]
    np.testing.assert_allclose(line, [[60.0, 60.0], tip], atol=1e-4)


def test_a_cameras_jpeg_is_logged_as_it_came_and_raw_colour_is_encoded(tmp_path):
    import dataclasses

    import cv2

    raw = _result(0)
    ok, buf = cv2.imencode(".jpg", raw.frame.rgbd.rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 30])
    assert ok
    jpeg = buf.tobytes()
    rgbd = dataclasses.replace(raw.frame.rgbd, rgb_jpeg=jpeg)
    sent = dataclasses.replace(raw, frame=dataclasses.replace(raw.frame, rgbd=rgbd))
    rrd = tmp_path / "r.rrd"
    sink = RerunSink(rrd, jpeg_quality=95)
    sink(sent)
    sink(_result(1))
    sink.close()
    first, second = _read(rrd)["/world/camera/image"]
    assert bytes(first["EncodedImage:blob"][0]) == jpeg  # not decoded and encoded again
    assert second["EncodedImage:media_type"] == ["image/jpeg"]
    encoded = bytes(second["EncodedImage:blob"][0])
    assert encoded.startswith(b"\xff\xd8\xff") and encoded != jpeg
    back = cv2.imdecode(np.frombuffer(encoded, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    assert back.shape == (CAM.height, CAM.width, 3)


def test_depth_every_nth_frame_reduced_by_default_full_on_request(tmp_path):
    counts = {}
    for name, kw, every, size in (
        ("default", {}, DEPTH_EVERY, (64 // DEPTH_SCALE, 48 // DEPTH_SCALE)),
        ("full", {"depth_every": 1, "depth_scale": 1}, 1, (64, 48)),
        ("thinner", {"depth_every": 3, "depth_scale": 8}, 3, (8, 6)),
    ):
        sink = RerunSink(tmp_path / f"{name}.rrd", **kw)
        for k in range(6):
            sink(_result(k))
        sink.close()
        rows = _read(tmp_path / f"{name}.rrd")["/world/camera/depth"]
        counts[name] = len(rows)
        assert len(rows) == len(range(0, 6, every)), name
        fmt = rows[0]["DepthImage:format"][0]
        assert (fmt["width"], fmt["height"]) == size, name
        # the thinned image's own intrinsics: the same field of view
        k_ = np.array(rows[0]["Pinhole:image_from_camera"][0]).reshape(3, 3).T
        np.testing.assert_allclose(k_[0, 0] * 64 / size[0], 50.0)
    assert counts == {"default": 3, "full": 6, "thinner": 2}


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"depth_every": 0}, "depth_every must be an integer ≥ 1, got 0"),
        ({"depth_scale": 1.5}, "depth_scale must be an integer ≥ 1, got 1.5"),
        ({"jpeg_quality": 101}, "jpeg_quality must be an integer 1..100, got 101"),
    ],
)
def test_bad_options_are_refused(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        RerunSink(tmp_path / "x.rrd", **kw)


def test_without_a_goal_or_map_nothing_stale_is_left(tmp_path):
    rrd = tmp_path / "r.rrd"
    sink = RerunSink(rrd)
    sink(_result(0))
    sink(_result(1, goal=None))
    sink.close()
    got = _read(rrd)
    # the goal and the path of frame 0 are cleared at frame 1
    assert [bool(r.get("Points3D:positions")) for r in got["/world/goal"]] == [True, False]
    assert [bool(r.get("LineStrips2D:strips")) for r in got["/map/path"]] == [True, False]


def test_the_path_is_planned_at_a_planners_rate_and_at_once_when_the_goal_returns(tmp_path):
    rrd = tmp_path / "r.rrd"
    sink = RerunSink(rrd)
    goals = [(4.0, 2.0)] * 12 + [None] + [(4.0, 2.0)] * 2  # frames 0.1 s apart
    for k, goal in enumerate(goals):
        sink(_result(k, goal=goal))
    sink.close()
    rows = _read(rrd)["/map/path"]
    step = SEC // 10
    planned = [(r["ros_time"] - 5 * SEC) // step for r in rows]
    period = round(PATH_PERIOD_S * 10)
    # every PATH_PERIOD_S, cleared with the goal, planned again on the goal's first frame back
    assert planned == [0, period, 12, 13]
    assert [bool(r["LineStrips2D:strips"]) for r in rows] == [True, True, False, True]
    assert len(_read(rrd)["/map/cost"]) >= len(goals)  # the map itself on every frame


def test_blueprint_answers_what_where_whom():
    import rerun.blueprint as rrb

    def views(c):
        for x in c.contents:
            if isinstance(x, rrb.Container):
                yield from views(x)
            else:
                yield x

    bp = blueprint()
    by_origin = {str(v.origin): v for v in views(bp.root_container)}
    assert set(by_origin) == {
        "world/camera/image",  # the camera with its boxes, depth not over it
        "world/camera/depth",
        "world/robot",  # 3-D in the robot's frame
        "map",  # from above
        "legend",
    }
    assert isinstance(by_origin["world/robot"], rrb.Spatial3DView)
    eye = by_origin["world/robot"].properties["EyeControls3D"]
    (x, y, z), (tx, _, _) = (
        eye.position.as_arrow_array().to_pylist()[0],
        eye.look_target.as_arrow_array().to_pylist()[0],
    )
    assert x < 0 < tx and z > 2 and y == 0  # behind and above the robot, looking ahead
    assert "Background" in by_origin["map"].properties  # light, not black


# --------------------------------------------------------------------------- size


@pytest.fixture(scope="module")
def sample_frames():
    """Six frames of the sample's scene at 15 s (a drawn person sprite): 640×480 with noise."""
    from sampleworld.world import T0, SampleWorld, Sprite

    h, w = 300, 120
    yy, xx = np.mgrid[0:h, 0:w]
    mask = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2 < 1
    sprite = Sprite(np.full((h, w, 3), 60, np.uint8), mask)
    world = SampleWorld([sprite])
    model = load_model()
    rng = np.random.default_rng(0)
    out = []
    for k in range(150, 156):
        ns = int(T0 + k * SEC // 10)
        rgb, z = world.sensor_frame(ns, rng)
        robot_xy, robot_yaw = world.robot_pose(ns)
        people = world.people_xy(ns)
        tracks = [_track(i, p, seen_ns=ns) for i, p in enumerate(people)]
        goal = np.array([9.8, 1.2])
        cost = model.predict(people - robot_xy, goal - robot_xy)
        costmap = SocialCostmap(ns, "odom", robot_xy - GRID.extent / 2, GRID.resolution, cost)
        out.append(
            FrameResult(
                SensorFrame(RgbdFrame(ns, rgb, z, world.camera), world.scan(ns, rng), None),
                world.camera_pose(ns),
                robot_xy,
                robot_yaw,
                Detections.empty(),
                [],
                tracks,
                people,
                costmap,
                goal,
                world.laser_pose(ns),
            )
        )
    return out


def test_a_recording_keeps_to_30_mb_for_the_24_s_sample(tmp_path, sample_frames):
    # 240 frames in ≤ 30 MB: ≤ 125 kB a frame; these frames (drawn sprites, less detail than
    # photographs) must stay well under it. Full depth is the option, ≈5 times as big.
    sizes = {}
    for name, kw in (("default", {}), ("full", {"depth_every": 1, "depth_scale": 1})):
        rrd = tmp_path / f"{name}.rrd"
        empty = tmp_path / f"{name}-empty.rrd"
        RerunSink(empty, **kw).close()
        sink = RerunSink(rrd, **kw)
        for r in sample_frames:
            sink(r)
        sink.close()
        sizes[name] = (rrd.stat().st_size - empty.stat().st_size) / len(sample_frames)
    assert sizes["default"] < 90_000, sizes
    assert sizes["full"] > 4 * sizes["default"], sizes


def test_rerun_missing_folder_is_created(tmp_path):
    sink = RerunSink(tmp_path / "a" / "b.rrd")
    sink.close()
    assert (tmp_path / "a" / "b.rrd").is_file()


def test_rerun_streams_to_a_running_viewer(tmp_path):
    # a viewer stand-in: the rerun binary as a server on loopback saving what it receives
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    from rerun.chunk import RrdReader

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    exe = Path(sys.executable).with_name("rerun")
    got = tmp_path / "received.rrd"
    env = {"HOME": str(tmp_path), "PATH": "/usr/bin:/bin", "RERUN_ANALYTICS": "0"}
    server = subprocess.Popen(
        [str(exe), "--port", str(port), "--save", str(got)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until it listens
            with socket.socket() as c:
                if c.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert server.poll() is None, server.stderr.read().decode()[-2000:]
            time.sleep(0.1)
        bag = write_recording(tmp_path / "rec", "mcap", n=4)
        sink = RerunSink(None, "live", url=f"rerun+http://127.0.0.1:{port}/proxy")
        cfg = Config(localize=LocalizeConfig(min_valid=4))
        replay_recording(
            [bag], tmp_path / "out", OnePerson(), load_model(), cfg, progress=False, sink=sink
        )
        sink.close()
        time.sleep(1.0)
    finally:
        # the rerun script runs the viewer binary as its child: end the session it leads
        import os
        import signal

        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(10)
    rows: Counter[str] = Counter()
    for chunk in RrdReader(got).stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
    assert rows["/world/costmap"] == 4 and rows["/world/camera/image"] == 4
