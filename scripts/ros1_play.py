"""Plays a ROS 1 bag to a running master and records what ``socialnav live --ros1`` publishes.

Run by Debian's /usr/bin/python3 (its rosbag and rospy), with ROS_MASTER_URI set:

    /usr/bin/python3 scripts/ros1_play.py BAG OUT.json [--realtime]

Default, lockstep: messages go out in the bag's order a few milliseconds apart (so that the
node receives them in that order across topics); once the bag has gone 150 ms past a colour
image, the player waits for that frame's cost map before going on, so that the node processes
every frame, as a replay does (tests/socialnav/test_live.py). ``--realtime``: messages go out on
the bag's clock and nobody waits, as from a robot (scripts/bench_live.py).

OUT.json: ``{"images": [stamp_ns, ...], "sent": {stamp: wall s}, "costmaps": {stamp: {...}},
"received": {stamp: wall s}, "people": {stamp: [[x, y], ...]}}``; wall times are
``time.monotonic()`` of this process.
"""

import json
import sys
import time

import rosbag
import rospy
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid

LOOKAHEAD_NS = 150_000_000
GAP_S = 0.004
WAIT_S = 20.0
SKIP = {"/ground_truth/people"}
RGB = "/xtion/rgb/image_raw"
CLOCK_TOPICS = {RGB, "/xtion/depth_registered/image_raw", "/scan", "/tf"}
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
    rospy.init_node("socialnav_player", disable_signals=True)
    costmaps, people, received = {}, {}, {}

    def on_cost(m):
        ns = m.header.stamp.to_nsec()
        received[ns] = time.monotonic()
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
    t0_wall, t0_bag = time.monotonic(), msgs[0][2]
    for topic, msg, stamp in msgs:
        if realtime:
            time.sleep(max(0.0, t0_wall + (stamp - t0_bag) / 1e9 - time.monotonic()))
        pubs[topic].publish(msg)
        if topic == RGB:
            sent[stamp] = time.monotonic()
            images.append(stamp)
            pending.append(stamp)
        if realtime:
            continue
        time.sleep(GAP_S)
        if topic not in CLOCK_TOPICS:  # the stamps the node's clock counts
            continue
        for s in [s for s in pending if stamp >= s + LOOKAHEAD_NS]:
            end = time.monotonic() + WAIT_S
            while s not in costmaps and time.monotonic() < end:
                time.sleep(0.002)
            pending.remove(s)
    # the last frames: the node hands them out after its wait for the lookahead
    end = time.monotonic() + (2.0 if realtime else WAIT_S)
    while any(s not in costmaps for s in pending) and time.monotonic() < end:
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
