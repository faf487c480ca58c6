"""``socialnav live``: the pipeline as a ROS node on the robot.

Subscribes to the head camera (colour, depth, camera_info), the laser scan, TF and the goal;
publishes, for every processed frame, the social cost map (nav_msgs/OccupancyGrid, int8 0..100,
in the world frame, stamped with the image's stamp) and the people it was made from
(geometry_msgs/PoseArray). Frames the processing cannot keep up with are dropped (the newest
is always taken); the same ``FrameProcessor`` as ``socialnav replay`` does the work, so a live
run and a replay of its recording agree.

Parameters come from a YAML file (``--params``), every key optional::

    profile: tiago-ros1              # default topics (tiago-ros1, tiago-ros2)
    topics: {rgb: /xtion/rgb/image_raw, depth: ..., camera_info: ..., scan: ..., goal: ...}
    world_frame: odom
    robot_frame: base_footprint
    goal: [4.0, 1.5]                 # fixed goal in the world frame (default: the goal topic)
    calib: head.yaml                 # camera pose from a calibration file instead of TF
    every: 1                         # run the network every N-th frame
    detector: auto                   # auto, pytorch, openvino, onnx
    imgsz: 640
    fast_imgsz: 320
    full_every: 4
    conf: 0.25
    model: weights.safetensors       # default: the shipped model
    pair_tolerance_ms: 16.7
    lookahead_ms: 150                # wait for TF and scans this far past an image (as replay)
    costmap_topic: /social_costmap
    people_topic: /social_costmap/people
    rerun: live.rrd                  # also write a rerun recording (complete once the node ends)

A colour or depth topic ending in ``/compressed`` or ``/compressedDepth`` is subscribed as
sensor_msgs/CompressedImage. Only ROS 1 (rospy) is implemented.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from bags.reader import PROFILES, SyncConfig, TopicMap
from costmap.grid import GRID, INPUT_CHANNELS
from socialnav.replay import FULL_EVERY

__all__ = ["LiveError", "LiveParams", "read_params", "run_ros1", "start_ros1_master"]

_DEBIAN_DIST = Path("/usr/lib/python3/dist-packages")


class LiveError(Exception):
    """The node cannot start (printed as one line by the CLI)."""


@dataclass(frozen=True)
class LiveParams:
    """The node's parameters (the ``--params`` file's keys; see the module docstring)."""

    profile: str = "tiago-ros1"
    topics: dict[str, str] = field(default_factory=dict)
    world_frame: str = "odom"
    robot_frame: str = "base_footprint"
    goal: tuple[float, float] | None = None
    calib: str | None = None
    every: int = 1
    detector: str = "auto"
    imgsz: int = 640
    fast_imgsz: int = 320
    full_every: int = FULL_EVERY
    conf: float = 0.25
    model: str | None = None
    pair_tolerance_ms: float = 16.666667
    lookahead_ms: float = 150.0
    costmap_topic: str = "/social_costmap"
    people_topic: str = "/social_costmap/people"
    rerun: str | None = None

    def topic_map(self) -> TopicMap:
        """The profile's topics with the overrides applied."""
        return replace(PROFILES[self.profile], **self.topics)


def _check(params: LiveParams, where: str) -> LiveParams:
    def bad(key: str, why: str) -> LiveError:
        return LiveError(f"{where}: {key}: {why}")

    for key in (
        "profile",
        "detector",
        "world_frame",
        "robot_frame",
        "costmap_topic",
        "people_topic",
    ):
        if not isinstance(getattr(params, key), str) or not getattr(params, key):
            raise bad(key, f"a non-empty string, not {getattr(params, key)!r}")
    for key in ("calib", "model", "rerun"):
        v = getattr(params, key)
        if v is not None and not isinstance(v, str):
            raise bad(key, f"a file name, not {v!r}")
    if params.rerun is not None and not params.rerun.endswith(".rrd"):
        raise bad("rerun", f"a .rrd file name, not {params.rerun!r}")
    if params.profile not in PROFILES:
        raise bad("profile", f"{params.profile!r} is not one of {', '.join(PROFILES)}")
    roles = {f.name for f in fields(TopicMap)} - {"odom"}
    for role, topic in params.topics.items():
        if role not in roles:
            raise bad("topics", f"unknown role {role!r}; roles: {', '.join(sorted(roles))}")
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise bad("topics", f"{role}: a topic name starting with '/', not {topic!r}")
    for key in ("imgsz", "fast_imgsz"):
        v = getattr(params, key)
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0 or v % 32:
            raise bad(key, f"a positive multiple of 32, not {v!r}")
    for key in ("every", "full_every"):
        v = getattr(params, key)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise bad(key, f"an integer ≥ 1, not {v!r}")
    if not isinstance(params.conf, int | float) or not 0.0 < params.conf < 1.0:
        raise bad("conf", f"between 0 and 1, not {params.conf!r}")
    for key in ("pair_tolerance_ms", "lookahead_ms"):
        v = getattr(params, key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v < 1e6:
            raise bad(key, f"a number of milliseconds ≥ 0 (below 1e6), not {v!r}")
    if params.detector not in ("auto", "pytorch", "openvino", "onnx"):
        raise bad("detector", f"auto, pytorch, openvino or onnx, not {params.detector!r}")
    if params.goal is not None:
        g = params.goal
        if (
            not isinstance(g, list | tuple)
            or len(g) != 2
            or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in g
            )
        ):
            raise bad("goal", f"[x, y] in metres, not {g!r}")
        params = replace(params, goal=(float(g[0]), float(g[1])))
    for key in ("calib", "model"):
        v = getattr(params, key)
        if v is not None and not Path(v).is_file():
            raise bad(key, f"file not found: {v}")
    return params


def read_params(path: str | Path | None) -> LiveParams:
    """The parameters in a YAML file (defaults for absent keys; None: all defaults).

    Raises:
        LiveError: unreadable file, unknown key or a bad value (the message names it).
    """
    if path is None:
        return _check(LiveParams(), "defaults")
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except OSError as err:
        msg = f"cannot read {path}: {err.strerror or err}"
        raise LiveError(msg) from err
    except UnicodeDecodeError as err:
        msg = f"{path}: not a text file ({err.reason} at byte {err.start})"
        raise LiveError(msg) from err
    except yaml.YAMLError as err:
        msg = f"{path}: not YAML: {str(err).splitlines()[0]}"
        raise LiveError(msg) from err
    if not isinstance(doc, dict):
        msg = f"{path}: expected a mapping of parameters, got {type(doc).__name__}"
        raise LiveError(msg)
    known = {f.name for f in fields(LiveParams)}
    unknown = sorted(set(doc) - known)
    if unknown:
        msg = f"{path}: unknown parameter {unknown[0]!r}; known: {', '.join(sorted(known))}"
        raise LiveError(msg)
    if "topics" in doc and not isinstance(doc["topics"], dict):
        msg = f"{path}: topics: a mapping role → topic, not {doc['topics']!r}"
        raise LiveError(msg)
    return _check(LiveParams(**doc), str(path))


def _import_rospy() -> Any:
    """rospy, from the environment or else from Debian's ROS 1 packages (appended after this
    environment's own packages, so that they never shadow them)."""
    try:
        import rospy
    except ImportError:
        if _DEBIAN_DIST.is_dir() and str(_DEBIAN_DIST) not in sys.path:
            sys.path.append(str(_DEBIAN_DIST))
        try:
            import rospy
        except ImportError as err:
            msg = (
                f"ROS 1 is not available ({err}): source your ROS setup, or on Debian install "
                "python3-rospy python3-sensor-msgs python3-nav-msgs python3-geometry-msgs "
                "python3-tf2-msgs"
            )
            raise LiveError(msg) from err
    return rospy


def _image_class(topic: str, compressed: type, raw: type) -> type:
    return compressed if topic.endswith(("/compressed", "/compressedDepth")) else raw


def _ros1_messages(rospy: Any) -> dict[str, type]:
    try:
        from geometry_msgs.msg import Pose, PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image, LaserScan
        from tf2_msgs.msg import TFMessage
    except ImportError as err:
        msg = (
            f"ROS 1 message packages missing ({err}); on Debian: python3-sensor-msgs "
            "python3-nav-msgs python3-geometry-msgs python3-tf2-msgs"
        )
        raise LiveError(msg) from err
    return {
        "Pose": Pose,
        "PoseArray": PoseArray,
        "PoseStamped": PoseStamped,
        "OccupancyGrid": OccupancyGrid,
        "CameraInfo": CameraInfo,
        "CompressedImage": CompressedImage,
        "Image": Image,
        "LaserScan": LaserScan,
        "TFMessage": TFMessage,
    }


def _ros1_time(rospy: Any, ns: int) -> Any:
    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def _ros1_grid(rospy: Any, m: dict[str, type], costmap: Any) -> Any:
    g = m["OccupancyGrid"]()
    g.header.stamp = _ros1_time(rospy, costmap.stamp_ns)
    g.header.frame_id = costmap.frame_id
    g.info.map_load_time = g.header.stamp
    g.info.resolution = float(costmap.resolution)
    g.info.height, g.info.width = costmap.cost.shape
    g.info.origin.position.x = float(costmap.origin_xy[0])
    g.info.origin.position.y = float(costmap.origin_xy[1])
    g.info.origin.orientation.w = 1.0
    g.data = costmap.to_occupancy_values().ravel().tolist()
    return g


def _ros1_people(rospy: Any, m: dict[str, type], stamp_ns: int, frame: str, xy: np.ndarray) -> Any:
    a = m["PoseArray"]()
    a.header.stamp = _ros1_time(rospy, stamp_ns)
    a.header.frame_id = frame
    for x, y in np.asarray(xy, dtype=np.float64).reshape(-1, 2):
        p = m["Pose"]()
        p.position.x, p.position.y = float(x), float(y)
        p.orientation.w = 1.0
        a.poses.append(p)
    return a


class _Status:
    """Every ``period`` seconds, one log line: frame rate, people, dropped and skipped frames."""

    def __init__(self, rospy: Any, sync: Any, proc: Any, period: float = 10.0) -> None:
        self.rospy, self.sync, self.proc, self.period = rospy, sync, proc, period
        self.t0 = time.monotonic()
        self.n0 = 0
        self.skipped0 = 0

    def frame(self, r: Any) -> None:
        now = time.monotonic()
        if now - self.t0 < self.period:
            return
        n = self.proc.counts["processed"]
        skipped = sum(self.sync.skipped.values()) + sum(self.proc.warn.counts.values())
        self.rospy.loginfo(
            "socialnav: %.1f frames/s, %d people in the cost map, %d frames skipped or dropped "
            "in the last %.0f s",
            (n - self.n0) / (now - self.t0),
            len(r.people),
            skipped - self.skipped0,
            now - self.t0,
        )
        self.t0, self.n0, self.skipped0 = now, n, skipped


def _warm_up(detector: Any, model: Any, shape: tuple[int, int] = (480, 640)) -> None:
    """Compile the detector(s) for a VGA image and trace the network before the first frame,
    which would otherwise wait a second or more (an alternating detector's count stays put)."""
    blank = np.zeros((*shape, 3), dtype=np.uint8)
    for d in (detector.full, detector.fast) if hasattr(detector, "full") else (detector,):
        d.detect(blank)
    model.predict_grids(np.zeros((1, INPUT_CHANNELS, GRID.size, GRID.size), dtype=np.float32))


def run_ros1(
    params: LiveParams, *, node_name: str = "socialnav", max_frames: int | None = None
) -> dict[str, Any]:
    """Run the node until ROS shuts down (Ctrl-C) or ``max_frames`` frames were processed.

    Returns:
        The summary of the run (as ``replay``'s, without outputs): frames, skips, timings.

    Raises:
        LiveError: rospy or the message packages are missing, or the calibration is unreadable.
    """
    from bags.stream import MessageSync
    from costmap.errors import ModelError
    from costmap.model import load_model
    from perception.errors import PerceptionError
    from socialnav.pipeline import FrameProcessor, ReplayConfig, ReplayError, calibration_file
    from socialnav.replay import make_detector

    rospy = _import_rospy()
    m = _ros1_messages(rospy)
    cfg = ReplayConfig(
        profile=params.profile,
        calib=params.calib,
        goal_xy=params.goal,
        world_frame=params.world_frame,
        robot_frame=params.robot_frame,
        every=params.every,
        sync=replace(
            SyncConfig(),
            pair_tolerance_ns=round(params.pair_tolerance_ms * 1e6),
            lookahead_ns=round(params.lookahead_ms * 1e6),
        ),
    )
    try:
        calibration = calibration_file(cfg)
    except ReplayError as err:
        raise LiveError(str(err)) from err
    try:
        detector = make_detector(
            params.detector, params.imgsz, params.conf, params.fast_imgsz, params.full_every
        )
        model = load_model(params.model)
    except (ModelError, PerceptionError, ValueError, OSError) as err:
        raise LiveError(str(err)) from err
    _warm_up(detector, model)
    proc = FrameProcessor(detector, model, cfg, calibration, name=node_name)
    sync = MessageSync(
        cfg.sync,
        calibration.camera if calibration is not None else None,
        tf_cache_ns=10**10,
        tf_target=None if calibration is not None else params.world_frame,
    )

    rospy.init_node(node_name)
    topics = params.topic_map()
    classes = {
        "rgb": _image_class(topics.rgb or "", m["CompressedImage"], m["Image"]),
        "depth": _image_class(topics.depth or "", m["CompressedImage"], m["Image"]),
        "camera_info": m["CameraInfo"],
        "scan": m["LaserScan"],
        "tf": m["TFMessage"],
        "tf_static": m["TFMessage"],
        "goal": m["PoseStamped"],
    }
    subs = []
    for role, cls in classes.items():
        topic = getattr(topics, role)
        if not topic or (role == "goal" and params.goal is not None):
            continue
        image = role in ("rgb", "depth")
        subs.append(
            rospy.Subscriber(
                topic,
                cls,
                lambda msg, role=role: sync.put(role, msg),
                queue_size=2 if image else 100,
                buff_size=2**24 if image else 65536,
                tcp_nodelay=True,
            )
        )
    # latched: a costmap layer that subscribes late still gets the newest map
    pub_cost = rospy.Publisher(params.costmap_topic, m["OccupancyGrid"], queue_size=2, latch=True)
    pub_people = rospy.Publisher(params.people_topic, m["PoseArray"], queue_size=2, latch=True)
    rospy.loginfo(
        "socialnav: %s + %s → %s (world frame %s)",
        topics.rgb,
        topics.depth,
        params.costmap_topic,
        proc.world,
    )
    sink = None
    if params.rerun is not None:
        from socialnav.viz import RerunSink

        sink = RerunSink(Path(params.rerun), node_name)
    t0 = None
    told: set[str] = set()
    jumps = 0
    quiet_since = time.monotonic()
    status = _Status(rospy, sync, proc)
    try:
        while not rospy.is_shutdown():
            frame = sync.next_frame(0.1)
            for reason in sync.skipped.keys() - told:  # say once why frames are not used
                told.add(reason)
                rospy.logwarn("socialnav: %s", reason)
            if frame is None:
                if time.monotonic() - quiet_since > 5.0:
                    quiet_since = time.monotonic()
                    rospy.logwarn(
                        "socialnav: no frame for 5 s: waiting for %s, %s and %s",
                        topics.rgb,
                        topics.depth,
                        topics.camera_info,
                    )
                continue
            quiet_since = time.monotonic()
            t0 = time.perf_counter() if t0 is None else t0
            if sync.time_jumps != jumps:  # the stream restarted in the past: so do the tracks
                jumps = sync.time_jumps
                proc.restart_tracking()
            r = proc.process(frame, sync.tf)
            if r is None:
                continue
            if sink is not None:
                sink(r)
            status.frame(r)
            if r.costmap is not None:
                with proc.stages("write"):
                    pub_cost.publish(_ros1_grid(rospy, m, r.costmap))
                    pub_people.publish(
                        _ros1_people(rospy, m, r.costmap.stamp_ns, r.costmap.frame_id, r.people)
                    )
            if max_frames is not None and proc.counts["processed"] >= max_frames:
                time.sleep(0.3)  # let the publishers' threads send the last maps
                break
    finally:
        for s in subs:
            s.unregister()
        rospy.signal_shutdown("socialnav live finished")
        if sink is not None:
            sink.close()
    # the frame rate counts from the first frame, not from the wait for the camera
    return proc.summary(sync.skipped, 0.0 if t0 is None else time.perf_counter() - t0)


def start_ros1_master(
    log_dir: Path, timeout: float = 30.0
) -> tuple[subprocess.Popen[bytes], dict[str, str]]:
    """Start Debian's ``rosmaster --core`` on a port the kernel picks, on the loopback.

    For tests and benchmarks. Returns the process (terminate it when done) and an environment
    for its clients (``ROS_MASTER_URI``, ``ROS_IP``, logs under ``log_dir``).

    Raises:
        LiveError: rosmaster is not installed or did not start within ``timeout`` seconds.
    """
    exe = Path("/usr/bin/rosmaster")
    if not exe.exists():
        msg = "rosmaster not found (Debian: apt install python3-rosmaster)"
        raise LiveError(msg)
    log_dir = Path(log_dir)
    env = dict(os.environ)
    env.update(ROS_LOG_DIR=str(log_dir), ROS_HOME=str(log_dir / "home"), ROS_IP="127.0.0.1")
    env.pop("ROS_MASTER_URI", None)
    (log_dir / "master.log").unlink(missing_ok=True)  # rosmaster appends: no stale port
    proc = subprocess.Popen(
        ["/usr/bin/python3", str(exe), "--core", "-p", "0"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    log = log_dir / "master.log"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        for line in log.read_text().splitlines() if log.exists() else []:
            # "Master initialized: port[0], uri[http://HOST:PORT/]"
            if "Master initialized" in line and "uri[" in line:
                port = line.split("uri[")[1].rstrip("]/").rsplit(":", 1)[1]
                env["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}/"
                return proc, env
        time.sleep(0.05)
    proc.terminate()
    proc.wait(10)
    msg = f"rosmaster did not start within {timeout:g} s (log: {log})"
    raise LiveError(msg)
