"""Plays a ROS 2 bag on a real DDS and records what ``socialnav live --ros2`` publishes.

Run by the ROS 2 environment's Python (rclpy), inside the same network namespace as the node:

    python scripts/ros2_play.py BAG OUT.json [--realtime] [--rate X] [--repeat N [--continuous]]
                                [--drop-camera FROM:TO] [--skip TOPIC ...] [--tf-best-effort]

The bag's messages go out as recorded, serialized (CDR, as ``ros2 bag play`` sends them), with
``/clock`` from the bag's time. Default, lockstep: a few milliseconds apart (so that the node
receives them in the bag's order across topics); before each colour image it waits for the cost
map of the one before, so that the node processes every frame, as a replay does
(tests/socialnav/test_ros2.py). ``--realtime``: on the bag's clock (``--rate`` times as fast)
and nobody waits, as from a robot (scripts/bench_live.py). ``--repeat N`` plays the bag N times,
its stamps restarting each time (a player restarted), or with ``--continuous`` going on where
the loop before ended (a robot's clock: every stamp of loop k moved k bag lengths later, the
messages restamped; the people and the robot still jump back); ``--drop-camera A:B`` leaves
out colour and depth images stamped A to B seconds into the bag (a camera that stops);
``--skip`` leaves topics out; ``--tf-best-effort`` publishes ``/tf`` best effort (as some TF
relays do) instead of reliable.

OUT.json: ``{"images": [stamp_ns, ...], "sent": {stamp: wall s}, "costmaps": {stamp: {...}},
"received": {stamp: wall s}, "people": {stamp: [[x, y], ...]}}``; wall times are
``time.monotonic()`` of this process; with ``--repeat``, images, sent and received are keyed
``"LOOP:STAMP"`` (costmaps and people keep the last loop's)."""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from pathlib import Path

GAP_S = 0.004
WAIT_S = 20.0
SKIP = {"/ground_truth/people"}
CLOCK_TOPICS = ("rgb", "depth", "scan", "tf")  # stamps that drive /clock


def _bag_messages(path: Path, skip: set[str]) -> tuple[list, dict]:
    """(topic, msgtype, stamp_ns, raw CDR) in recorded order, and the roles' topics."""
    from rosbags.highlevel import AnyReader

    from bags.reader import Recording, typestore_for

    with Recording([path]) as rec:
        topics = rec.topics
    out = []
    with AnyReader([path], default_typestore=typestore_for(False)) as reader:
        for conn, t, raw in reader.messages():
            if conn.topic in skip:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == "tf2_msgs/msg/TFMessage":
                stamp = max(
                    tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec for tr in msg.transforms
                )
            elif hasattr(msg, "header"):
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            else:
                stamp = t
            out.append((conn.topic, conn.msgtype, stamp, bytes(raw)))
    roles = {
        r: getattr(topics, r)
        for r in ("rgb", "depth", "camera_info", "scan", "tf", "tf_static", "goal")
    }
    return out, roles


def _restamp(msgtype: str, raw: bytes, shift_ns: int, typestore) -> bytes:
    """The serialized message with every header stamp ``shift_ns`` later."""
    if shift_ns == 0:
        return raw
    if msgtype == "tf2_msgs/msg/TFMessage":
        msg = typestore.deserialize_cdr(raw, msgtype)
        for tr in msg.transforms:
            ns = tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec + shift_ns
            tr.header.stamp.sec, tr.header.stamp.nanosec = divmod(ns, 10**9)
        return bytes(typestore.serialize_cdr(msg, msgtype))
    fields = typestore.fielddefs[msgtype][1]
    if not fields or fields[0][0] != "header":
        return raw  # no stamp to move
    # a message that starts with a std_msgs/Header: its stamp right after the 4-byte CDR
    # encapsulation header, int32 seconds and uint32 nanoseconds in the encapsulation's order
    order = "<" if raw[1] == 1 else ">"
    sec, nsec = struct.unpack_from(order + "iI", raw, 4)
    sec, nsec = divmod(sec * 10**9 + nsec + shift_ns, 10**9)
    return raw[:4] + struct.pack(order + "iI", sec, nsec) + raw[12:]


def _class(msgtype: str) -> type:
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("bag")
    ap.add_argument("out")
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--continuous", action="store_true", help="with --repeat: time goes on")
    ap.add_argument("--drop-camera", metavar="FROM:TO")
    ap.add_argument("--skip", nargs="*", default=[])
    ap.add_argument("--tf-best-effort", action="store_true")
    ap.add_argument("--timeout", type=float, default=180.0, help="wait for the node [s]")
    args = ap.parse_args()

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    msgs, roles = _bag_messages(Path(args.bag), SKIP | set(args.skip))
    by_topic = {v: k for k, v in roles.items() if v}
    t_bag0 = min(m[2] for m in msgs if m[0] != roles["tf_static"])
    # --continuous: a loop is as long as its camera images span and one period more (the
    # camera keeps its rate across the seam), and longer than every other stamp's span
    rgb = sorted(m[2] for m in msgs if m[0] == roles["rgb"])
    period = sorted(b - a for a, b in zip(rgb, rgb[1:]))[len(rgb) // 2] if len(rgb) > 1 else 10**8
    length_ns = rgb[-1] - rgb[0] + period if rgb else period
    last = max(m[2] for m in msgs if by_topic.get(m[0]) in CLOCK_TOPICS)
    while t_bag0 + length_ns <= last:
        length_ns += period
    from bags.reader import typestore_for

    typestore = typestore_for(False)
    drop = None
    if args.drop_camera:
        a, b = (float(v) for v in args.drop_camera.split(":"))
        drop = (t_bag0 + round(a * 1e9), t_bag0 + round(b * 1e9))

    rclpy.init()
    node = Node("socialnav_player")
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    pubs = {}
    for topic, msgtype, _, _ in msgs:
        if topic not in pubs:
            static = topic in (roles["tf_static"], roles["goal"])
            # images: reliable, keep last 10 (image_transport's default); others deeper
            depth = 10 if topic in (roles["rgb"], roles["depth"]) else 100
            qos = latched if static else depth
            if topic == roles["tf"] and args.tf_best_effort:
                qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
            pubs[topic] = node.create_publisher(_class(msgtype), topic, qos)
    from rosgraph_msgs.msg import Clock

    clock = node.create_publisher(Clock, "/clock", 10)
    costmaps, people, received = {}, {}, {}
    loop = [0]

    def key(ns: int) -> int | str:
        """A stamp, or with --repeat the loop and the stamp (stamps repeat)."""
        return ns if args.repeat == 1 else f"{loop[0]}:{ns}"

    def on_cost(m):
        ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        received[key(ns)] = time.monotonic()
        costmaps[ns] = {
            "frame_id": m.header.frame_id,
            "width": m.info.width,
            "height": m.info.height,
            "resolution": m.info.resolution,
            "origin": [m.info.origin.position.x, m.info.origin.position.y],
            "data": list(m.data),
        }

    def on_people(m):
        ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        people[ns] = [[p.position.x, p.position.y] for p in m.poses]

    subs = [
        node.create_subscription(
            _class("nav_msgs/msg/OccupancyGrid"), "/social_costmap", on_cost, latched
        ),
        node.create_subscription(
            _class("geometry_msgs/msg/PoseArray"), "/social_costmap/people", on_people, latched
        ),
    ]
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    import threading

    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    deadline = time.monotonic() + args.timeout
    wanted = [t for t in roles.values() if t and t in pubs]
    while time.monotonic() < deadline:
        ready = all(pubs[t].get_subscription_count() > 0 for t in wanted)
        if ready and all(s.get_publisher_count() > 0 for s in subs):
            break
        time.sleep(0.1)
    else:
        sys.exit("the node never subscribed")
    time.sleep(0.5)
    images, pending, sent = [], [], {}
    for k in range(args.repeat):
        loop[0] = k
        shift = k * length_ns if args.continuous else 0
        if k == 0 or not args.continuous:
            t0_wall = time.monotonic()
        for topic, msgtype, recorded, raw in msgs:
            role = by_topic.get(topic)
            if drop and role in ("rgb", "depth") and drop[0] <= recorded <= drop[1]:
                continue
            stamp = recorded + shift  # what it goes out stamped with
            if shift and topic != roles["tf_static"]:
                raw = _restamp(msgtype, raw, shift, typestore)
            if args.realtime:
                due = t0_wall + (stamp - t_bag0) / 1e9 / args.rate
                time.sleep(max(0.0, due - time.monotonic()))
            if role == "rgb" and not args.realtime:
                # lockstep: the previous frame's cost map first, so that the node never has
                # two frames ready at once (it would take the newer)
                for s in pending:
                    end = time.monotonic() + WAIT_S
                    while key(s) not in received and time.monotonic() < end:
                        time.sleep(0.002)
                pending.clear()
            if role in CLOCK_TOPICS:
                c = Clock()
                c.clock.sec, c.clock.nanosec = divmod(stamp, 1_000_000_000)
                clock.publish(c)
            pubs[topic].publish(raw)
            if role == "rgb":
                sent[key(stamp)] = time.monotonic()
                images.append(key(stamp))
                pending.append(stamp)
            if args.realtime:
                continue
            time.sleep(GAP_S)
        if k + 1 < args.repeat and not args.continuous:  # the stamps start again: a restart
            time.sleep(0.5)
    end = time.monotonic() + (2.0 if args.realtime else WAIT_S)
    while any(key(s) not in received for s in pending) and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.5)
    with open(args.out, "w") as f:
        json.dump(
            {
                "images": images,
                "sent": sent,
                "costmaps": costmaps,
                "received": received,
                "people": people,
            },
            f,
        )
    ex.shutdown(timeout_sec=1.0)
    spin.join(5.0)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    main()
