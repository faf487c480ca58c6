"""Plays a ROS 1 bag to a running master and records what ``socialnav live --ros1`` publishes.

Run by Debian's /usr/bin/python3 (its rosbag and rospy), with ROS_MASTER_URI set:

    /usr/bin/python3 scripts/ros1_play.py BAG OUT.json [--realtime] [--repeat N]

Default, lockstep: messages go out in the bag's order a few milliseconds apart (so that the node
receives them in that order across topics); before each colour image it waits for the cost map
of the one before, so that the node processes every frame, as a replay does
(tests/socialnav/test_live.py). ``--realtime``: messages go out on the bag's clock and nobody
waits, as from a robot (scripts/bench_live.py). ``--repeat N`` plays it N times, its time
jumping back each time.

OUT.json: ``{"images": [stamp_ns, ...], "sent": {stamp: wall s}, "costmaps": {stamp: {...}},
"received": {stamp: wall s}, "people": {stamp: [[x, y], ...]}}``; wall times are
``time.monotonic()`` of this process; with ``--repeat``, images, sent and received are keyed
``"LOOP:STAMP"``."""

import json
import sys
import time

import rosbag
import rospy
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid

GAP_S = 0.004
WAIT_S = 20.0
SKIP = {"/ground_truth/people"}
RGB = "/xtion/rgb/image_raw"
NODE_TOPICS = {
    RGB,
    "/xtion/depth_registered/image_raw",
    "/xtion/rgb/camera_info",
    "/scan",
    "/tf",
    "/tf_static",
    "/move_base_simple/goal",
}


def _stamp(topic, msg):
    if topic in ("/tf", "/tf_static"):
        return max(t.header.stamp.to_nsec() for t in msg.transforms)
    return msg.header.stamp.to_nsec()


def main():
    bag_path, out_path = sys.argv[1], sys.argv[2]
    realtime = "--realtime" in sys.argv[3:]
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 1
    rospy.init_node("socialnav_player", disable_signals=True)
    costmaps, people, received = {}, {}, {}
    loop = [0]

    def key(ns):
        return ns if repeat == 1 else f"{loop[0]}:{ns}"

    def on_cost(m):
        ns = m.header.stamp.to_nsec()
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
        people[m.header.stamp.to_nsec()] = [[p.position.x, p.position.y] for p in m.poses]

    subs = [
        rospy.Subscriber("/social_costmap", OccupancyGrid, on_cost),
        rospy.Subscriber("/social_costmap/people", PoseArray, on_people),
    ]
    with rosbag.Bag(bag_path) as bag:
        msgs = [(t, m, _stamp(t, m)) for t, m, _ in bag.read_messages() if t not in SKIP]
    pubs = {}
    for topic, msg, _ in msgs:
        if topic not in pubs:
            latch = topic in ("/tf_static", "/move_base_simple/goal")
            pubs[topic] = rospy.Publisher(topic, type(msg), queue_size=1000, latch=latch)
    deadline = time.monotonic() + 180.0
    while time.monotonic() < deadline:
        ready = all(pubs[t].get_num_connections() > 0 for t in NODE_TOPICS if t in pubs)
        if ready and all(s.get_num_connections() > 0 for s in subs):
            break
        time.sleep(0.1)
    else:
        sys.exit("the node never subscribed")
    time.sleep(0.5)
    images, pending, sent = [], [], {}
    for k in range(repeat):
        loop[0] = k
        t0_wall, t0_bag = time.monotonic(), msgs[0][2]
        for topic, msg, stamp in msgs:
            if realtime:
                time.sleep(max(0.0, t0_wall + (stamp - t0_bag) / 1e9 - time.monotonic()))
            if topic == RGB and not realtime:
                # lockstep: the previous frame's cost map first, so that the node never has
                # two frames ready at once (it would take the newer)
                for s in pending:
                    end = time.monotonic() + WAIT_S
                    while key(s) not in received and time.monotonic() < end:
                        time.sleep(0.002)
                pending.clear()
            pubs[topic].publish(msg)
            if topic == RGB:
                sent[key(stamp)] = time.monotonic()
                images.append(key(stamp))
                pending.append(stamp)
            if realtime:
                continue
            time.sleep(GAP_S)
        if k + 1 < repeat:
            time.sleep(0.5)
    # the last frames
    end = time.monotonic() + (2.0 if realtime else WAIT_S)
    while any(key(s) not in received for s in pending) and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.5)
    with open(out_path, "w") as f:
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


if __name__ == "__main__":
    main()
