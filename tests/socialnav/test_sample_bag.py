"""The sample recording made from real photographs, seen by the real YOLOv8n."""

import numpy as np

from bags.reader import Recording
from perception.detector import UltralyticsDetector
from perception.localize import localize
from sampleworld.world import SampleWorld, read_ground_truth


def test_real_detector_finds_the_people_in_view(sample_bag, sprites):
    world = SampleWorld(sprites)
    truth = read_ground_truth(sample_bag)
    det = UltralyticsDetector(conf=0.25)
    checked = 0
    with Recording([sample_bag]) as rec:
        for k, f in enumerate(rec.frames()):
            if k % 10 != 5:
                continue
            ns = f.rgbd.stamp_ns
            pose = rec.tf.lookup("odom", f.rgbd.camera.frame_id, ns)
            gt = truth[ns][:, :2]
            want = world.fully_in_view(ns) & (np.linalg.norm(gt - pose.translation[:2], axis=1) < 6)
            d = det.detect(f.rgbd.rgb)
            obs, _ = localize(ns, f.rgbd.depth, f.rgbd.camera, pose, d.boxes, d.scores)
            xy = np.array([o.xy for o in obs]).reshape(-1, 2)
            for p in gt[want]:
                assert len(xy) and np.linalg.norm(xy - p, axis=1).min() < 0.5, (k, p)
                checked += 1
    assert checked >= 10
