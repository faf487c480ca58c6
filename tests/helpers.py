"""Helpers shared by tests of several packages (a test module never imports another)."""

from pathlib import Path

import numpy as np
import pytest

from perception.detector import Detections

# --------------------------------------------------------------------------- detectors


class NoPeople:
    def detect(self, rgb):
        return Detections.empty()


class OnePerson:
    """A box over the whole (tiny) test image: depth 1 + k m, straight ahead."""

    def detect(self, rgb):
        h, w = rgb.shape[:2]
        return Detections(np.array([[0.0, 0.0, w, h]]), np.array([0.9]))


# --------------------------------------------------------------------------- depth


#: The camera of ``render_floor``: VGA, 522 px focal length.
K = np.array([[522.0, 0.0, 320.5], [0.0, 522.0, 240.5], [0.0, 0.0, 1.0]])


def render_floor(h, pitch, roll, noise, rng):
    """Depth of the floor seen by a camera at height h with pitch/roll, plus a person and a wall."""
    from calib.calibfile import camera_pose

    pose = camera_pose(np.array([0.0, 0.0, h]), roll, pitch, 0.0)
    v, u = np.mgrid[0:480, 0:640]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    dz = rays @ pose.rotation[2]  # z of each ray in the robot frame
    with np.errstate(divide="ignore"):
        depth = np.where(dz < -1e-6, -h / dz, np.nan)
    depth[depth > 8.0] = np.nan
    depth[150:420, 250:330] = 2.2  # a person standing 2.2 m away: a vertical blob
    depth[:, :60] = 3.0  # a wall at the left edge
    depth = depth * (1 + noise * rng.standard_normal(depth.shape))
    depth[rng.random(depth.shape) < 0.2] = np.nan  # invalid pixels
    return depth


# --------------------------------------------------------------------------- live against replay


def _replay_costmaps(bag: Path, out: Path, detector_args: dict) -> tuple[dict, dict]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from costmap.model import load_model
    from socialnav.replay.recording import replay_recording
    from socialnav.runtime import make_detector

    replay_recording([bag], out, make_detector(**detector_args), load_model(), progress=False)
    (mcap_file,) = (out / "bag").glob("*.mcap")
    grids, people = {}, {}
    with open(mcap_file, "rb") as f:
        for _, c, _, m in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            if c.topic == "/social_costmap":
                grids[ns] = m
            else:
                people[ns] = np.array([[p.position.x, p.position.y] for p in m.poses]).reshape(
                    -1, 2
                )
    return grids, people


def assert_live_equals_replay(live: dict, bag: Path, out: Path, det: dict) -> tuple[dict, dict]:
    """A node's 30 published maps (a player's OUT.json) equal ``socialnav replay``'s on the same
    recording, cell for cell, with the same people; returns the node's maps and people."""
    assert len(live["images"]) == 30
    live_grids = {int(k): v for k, v in live["costmaps"].items()}
    live_people = {int(k): np.array(v).reshape(-1, 2) for k, v in live["people"].items()}
    assert sorted(live_grids) == live["images"]  # a cost map for every frame, at its stamp
    grids, people = _replay_costmaps(bag, out, det)
    assert sorted(grids) == sorted(live_grids)
    for ns, g in grids.items():
        lg = live_grids[ns]
        assert lg["frame_id"] == g.header.frame_id == "odom"
        assert (lg["width"], lg["height"]) == (120, 120)
        assert lg["resolution"] == pytest.approx(0.2)
        assert lg["origin"] == pytest.approx([g.info.origin.position.x, g.info.origin.position.y])
        # the same messages through the same pairing and FrameProcessor: cell for cell
        assert np.array_equal(np.array(lg["data"], dtype=np.int8), np.asarray(g.data, np.int8))
        np.testing.assert_allclose(live_people[ns], people[ns], atol=1e-9)
    return live_grids, live_people
