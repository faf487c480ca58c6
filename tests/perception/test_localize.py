import math

import numpy as np
import pytest

from calib.calibfile import camera_pose
from calib.camera import CameraModel, depth_sigma
from perception.localize import OUT_OF_RANGE, TOO_FEW_DEPTH, LocalizeConfig, box_depth, localize

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
CAM = CameraModel(640, 480, K, [], "none", "cam")
NO_BODY = LocalizeConfig(body_radius=0.0)


def level_camera(height=1.0, pitch=0.0, yaw=0.0, xy=(0.0, 0.0)):
    """World ← optical for a camera at ``height`` above ``xy`` looking along ``yaw``."""
    return camera_pose(np.array([xy[0], xy[1], height]), 0.0, pitch, yaw)


def box_at(u, v, half_w=20, half_h=60):
    """A box whose torso region is centred on pixel (u, v)."""
    # region_y spans 0.15-0.55 of the box height: its centre is at 0.35
    h = 2 * half_h
    return np.array([u - half_w, v - 0.35 * h, u + half_w, v + 0.65 * h])


def flat_depth(z):
    return np.full((480, 640), z, np.float32)


def test_centre_pixel_lands_straight_ahead():
    box = box_at(320, 240)
    (o,), rejected = localize(7, flat_depth(3.0), CAM, level_camera(), box[None], [0.9], NO_BODY)
    assert not rejected
    # optical z is forward = world +x; the point is 3 m ahead, dropped onto the floor
    np.testing.assert_allclose(o.xy, [3.0, 0.0], atol=1e-6)
    assert o.stamp_ns == 7 and o.score == pytest.approx(0.9)


def test_pixel_at_known_depth_with_yawed_camera_and_body_radius():
    # pixel 100 px right of centre at z = 2.5: x_opt = 2.5·100/500 = 0.5 (to the right = world −y)
    cam_pose = level_camera(yaw=math.pi / 2, xy=(1.0, 2.0))  # looking along world +y
    (o,), _ = localize(0, flat_depth(2.5), CAM, cam_pose, box_at(420, 240)[None], [1.0])
    # in the camera's horizontal frame the point is (forward 2.5, right 0.5); the body radius
    # pushes it 0.15 m further along that direction
    d = np.array([2.5, 0.5]) / math.hypot(2.5, 0.5)
    fwd, right = np.array([2.5, 0.5]) + 0.15 * d
    # forward = world +y, right = world +x
    np.testing.assert_allclose(o.xy, [1.0 + right, 2.0 + fwd], atol=1e-6)


def test_tilted_head_projects_onto_the_floor():
    # camera 1.2 m high, pitched down 15°: a point at optical depth z seen at pixel centre lies
    # z·cos15° ahead and z·sin15° lower
    pose = level_camera(height=1.2, pitch=math.radians(15.0))
    (o,), _ = localize(0, flat_depth(4.0), CAM, pose, box_at(320, 240)[None], [1.0], NO_BODY)
    np.testing.assert_allclose(o.xy, [4.0 * math.cos(math.radians(15.0)), 0.0], atol=1e-6)


def test_distortion_is_undone():
    dist = CameraModel(640, 480, K, [-0.2, 0.05, 0.0, 0.0, 0.0], "plumb_bob", "cam")
    # where does the ray with normalised coordinates (0.3, 0) appear in the distorted image?
    (u, v) = dist.project(np.array([[0.3 * 3.0, 0.0, 3.0]]))[0]
    assert u < 320 + 0.3 * 500  # barrel distortion pulls it in
    (o,), _ = localize(0, flat_depth(3.0), dist, level_camera(), box_at(u, v)[None], [1.0], NO_BODY)
    np.testing.assert_allclose(o.xy, [3.0, -0.9], atol=2e-3)


def test_box_mostly_background_picks_the_person():
    depth = flat_depth(5.0)  # a wall
    box = box_at(320, 240, half_w=50)
    depth[:, 330:350] = 2.0  # a thin person covering a fifth of the torso region
    z, (u, v) = box_depth(depth, box)
    assert z == pytest.approx(2.0) and (u, v) == (320.0, 240.0)
    assert np.median(depth[int(box[1]) : int(box[3]), int(box[0]) : int(box[2])]) == 5.0


def test_16uc1_zeros_and_32fc1_nan_are_invalid():
    z0 = flat_depth(0.0)
    z0[200:260, 300:340] = 3.0  # only a few valid pixels in the torso region
    nan = np.where(z0 > 0, z0, np.nan).astype(np.float32)
    for depth in (z0, nan):
        z, _ = box_depth(depth, box_at(320, 240))
        assert z == pytest.approx(3.0)


def test_box_without_valid_depth_is_rejected_and_counted():
    obs, rejected = localize(
        0, flat_depth(np.nan), CAM, level_camera(), box_at(320, 240)[None], [1]
    )
    assert obs == [] and rejected == {TOO_FEW_DEPTH: 1}
    obs, rejected = localize(0, flat_depth(9.5), CAM, level_camera(), box_at(320, 240)[None], [1])
    assert obs == [] and rejected == {OUT_OF_RANGE: 1}


def test_box_touching_the_image_border():
    box = np.array([-40.0, 100.0, 30.0, 470.0])  # half outside on the left
    (o,), _ = localize(0, flat_depth(2.0), CAM, level_camera(), box[None], [1.0], NO_BODY)
    # cut by the border: searched across the visible width (columns 0..29), the person's
    # column is the median of their pixels, 14.5 — not the box's centre outside the image
    np.testing.assert_allclose(o.xy, [2.0, -2.0 * (14.5 - 320.0) / 500.0], atol=1e-6)


def test_covariance_grows_with_range_and_lies_along_the_ray():
    covs = []
    for z in (1.0, 3.0, 6.0):
        (o,), _ = localize(0, flat_depth(z), CAM, level_camera(), box_at(320, 240)[None], [1.0])
        covs.append(o.cov)
    along = [c[0, 0] for c in covs]
    assert along[0] < along[1] < along[2]
    # straight ahead the depth error is along world x: var x − body² ≈ σ_z² (z = 6)
    assert covs[2][0, 0] - 0.05**2 == pytest.approx(float(depth_sigma(6.0)) ** 2, rel=0.05)
    assert abs(covs[2][0, 1]) < 1e-3 * covs[2][0, 0]
    # rotating the camera rotates the covariance
    (o,), _ = localize(
        0, flat_depth(6.0), CAM, level_camera(yaw=math.pi / 2), box_at(320, 240)[None], [1.0]
    )
    np.testing.assert_allclose(o.cov, covs[2][::-1, ::-1], rtol=1e-3, atol=1e-8)


def test_observation_record_validates_shapes():
    from calib.errors import CalibError
    from calib.records import PersonObservation

    with pytest.raises(CalibError, match=r"xy: expected shape \(2,\)"):
        PersonObservation(0, np.zeros(3), np.eye(2))
    with pytest.raises(CalibError, match="positive definite"):
        PersonObservation(0, np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(CalibError, match="symmetric"):
        PersonObservation(0, np.zeros(2), np.array([[1.0, 0.1], [0.0, 1.0]]))
    with pytest.raises(CalibError, match="positive definite"):  # eigenvalues 3 and −1
        PersonObservation(0, np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]))
    # symmetric within np.allclose's tolerance, both eigenvalues positive: accepted
    PersonObservation(0, np.zeros(2), np.array([[1.0, 0.5], [0.5 + 1e-9, 1.0]]))


def test_order_statistics_are_numpys_to_the_bit():
    from perception.localize import median, percentile

    assert percentile(np.array([5.0, 1.0, 4.0, 2.0, 3.0]), 20) == pytest.approx(1.8)
    assert median(np.array([4.0, 1.0, 3.0, 2.0])) == 2.5
    rng = np.random.default_rng(7)
    for n in [1, 2, 3, 4, 5, 20, 21, 99, 100, 513]:
        for _ in range(20):
            d = rng.uniform(0.4, 8.0, n) if n % 2 else rng.integers(400, 900, n) / 100.0
            for q in (5.0, 20.0, 50.0, 97.5):
                assert percentile(d, q) == np.percentile(d, q)
            assert median(d) == np.median(d)


def test_person_partly_behind_a_nearer_one_gets_their_own_depth():
    depth = flat_depth(6.0)
    behind = box_at(320, 200, half_w=30, half_h=50)
    front = np.array([300.0, 150.0, 325.0, 420.0])  # feet lower: nearer
    depth[:, :] = 4.0  # the person behind, everywhere in view …
    depth[150:420, 300:325] = 2.0  # … except where the nearer one covers most of the torso
    (o_behind, o_front), _ = localize(
        0, depth, CAM, level_camera(), np.array([behind, front]), [0.9, 0.9], NO_BODY
    )
    assert o_behind.xy[0] == pytest.approx(4.0, abs=1e-6)
    assert o_front.xy[0] == pytest.approx(2.0, abs=1e-6)
    # without the other box the nearer person's depth wins
    z, _ = box_depth(depth, behind)
    assert z == pytest.approx(2.0)


def test_a_second_longer_box_of_the_same_person_is_not_an_occluder():
    # NMS can keep two boxes of one person (torso only, and down to the feet): the longer one
    # has the lower bottom but must not hide the shorter one's pixels
    depth = flat_depth(4.0)
    short = np.array([300.0, 200.0, 340.0, 280.0])
    long_ = np.array([300.0, 200.0, 341.0, 340.0])
    obs, rejected = localize(0, depth, CAM, level_camera(), np.stack([short, long_]), [0.5, 0.4])
    assert not rejected and len(obs) == 2
    np.testing.assert_allclose(obs[0].xy, obs[1].xy, atol=0.01)
    # a nearer person's box overlapping only part of the width still hides its pixels
    depth[:, 290:318] = 2.0  # covers 6 of the 16 columns of the short box's torso region
    near = np.array([290.0, 150.0, 318.0, 400.0])
    (far, close), _ = localize(0, depth, CAM, level_camera(), np.stack([short, near]), [0.5, 0.9])
    assert np.hypot(*far.xy) > 3.9 and np.hypot(*close.xy) < 2.2


def test_a_sliver_of_a_person_at_the_border_is_placed_at_the_person_not_the_wall():
    # a person almost out of view: 8 columns of them at 2.9 m beside a wall at 5 m fill a box
    # cut by the left border; the wall is most of the box's pixels
    depth = flat_depth(5.0)
    depth[:, 0:8] = 2.9
    box = np.array([0.0, 100.0, 60.0, 300.0])
    (o,), rejected = localize(0, depth, CAM, level_camera(), box[None], [0.7], NO_BODY)
    assert not rejected
    assert o.xy[0] == pytest.approx(2.9, abs=0.01)  # forward: the person's depth
    # their column, not the box's centre: u ≈ 3.5 px → 2.9 · (320 − 3.5) / 500 m to the left
    assert o.xy[1] == pytest.approx(2.9 * (320 - 3.5) / 500, abs=0.02)
