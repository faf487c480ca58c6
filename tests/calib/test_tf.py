import numpy as np
import pytest

from calib.errors import CalibError, ConnectivityError, ExtrapolationError, UnknownFrameError
from calib.tf import TfBuffer
from calib.transform import Transform, quat_to_matrix, rpy_to_matrix

S = np.sqrt(0.5)
SEC = 1_000_000_000


def _t(x=0.0, y=0.0, z=0.0, R=None):
    return Transform(np.eye(3) if R is None else R, np.array([x, y, z]))


def _tiago_like():
    tf = TfBuffer()
    tf.set_transform("odom", "base_footprint", 0, _t(1.0, 0, 0))
    tf.set_transform("odom", "base_footprint", 2 * SEC, _t(3.0, 0, 0, quat_to_matrix([0, 0, S, S])))
    tf.set_transform("base_footprint", "base_link", 0, _t(0, 0, 0.0985), static=True)
    tf.set_transform(
        "base_link", "head", 0, _t(0.2, 0, 1.0, rpy_to_matrix(0, np.pi / 2, 0)), static=True
    )
    return tf


def test_static_chain_by_hand():
    tf = _tiago_like()
    # head origin in base_footprint: (0.2, 0, 1.0985); head x axis points down after pitching 90°
    T = tf.lookup("base_footprint", "head", 5 * SEC)
    np.testing.assert_allclose(T.apply(np.array([[0.0, 0, 0]])), [[0.2, 0, 1.0985]], atol=1e-12)
    np.testing.assert_allclose(T.apply(np.array([[1.0, 0, 0]])), [[0.2, 0, 0.0985]], atol=1e-12)


def test_dynamic_interpolation_midpoint():
    tf = _tiago_like()
    T = tf.lookup("odom", "base_footprint", SEC)  # halfway: x = 2, yaw = 45°
    np.testing.assert_allclose(T.translation, [2.0, 0, 0])
    np.testing.assert_allclose(T.apply(np.array([1.0, 0, 0])), [2 + S, S, 0], atol=1e-12)
    # a point of the head seen from odom at t = 0: base at x = 1
    P = tf.lookup("odom", "head", 0).apply(np.zeros(3))
    np.testing.assert_allclose(P, [1.2, 0, 1.0985], atol=1e-12)


def test_lookup_between_branches_and_inverse():
    tf = _tiago_like()
    tf.set_transform("base_link", "laser", 0, _t(0.2, 0, 0.0), static=True)
    T = tf.lookup("laser", "head", 0)
    np.testing.assert_allclose(T.apply(np.zeros(3)), [0, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose((T @ tf.lookup("head", "laser", 0)).matrix(), np.eye(4), atol=1e-12)


def test_extrapolation_errors_name_frames_and_times():
    tf = _tiago_like()
    with pytest.raises(ExtrapolationError, match=r"'odom' → 'base_footprint' at 3\.000 s is after"):
        tf.lookup("odom", "head", 3 * SEC)
    with pytest.raises(ExtrapolationError, match=r"known 0\.000 s \.\. 2\.000 s"):
        tf.lookup("odom", "head", -1)
    tol = TfBuffer(tolerance_ns=SEC // 2)
    tol.set_transform("odom", "base", 0, _t(1.0))
    np.testing.assert_allclose(tol.lookup("odom", "base", SEC // 2).translation, [1, 0, 0])


def test_unknown_and_disconnected_frames():
    tf = _tiago_like()
    with pytest.raises(UnknownFrameError, match="unknown frame 'map'"):
        tf.lookup("map", "head", 0)
    tf.set_transform("world", "camera", 0, _t(), static=True)
    with pytest.raises(
        ConnectivityError, match=r"'camera' \(tree of 'world'\) and 'odom' \(tree of 'odom'\)"
    ):
        tf.lookup("odom", "camera", 0)


def test_cache_length_drops_old_samples():
    tf = TfBuffer(cache_ns=SEC)
    for k in range(5):
        tf.set_transform("odom", "base", k * SEC, _t(float(k)))
    np.testing.assert_allclose(tf.lookup("odom", "base", int(3.5 * SEC)).translation, [3.5, 0, 0])
    with pytest.raises(ExtrapolationError):
        tf.lookup("odom", "base", SEC)


def test_out_of_order_and_bad_edges():
    tf = TfBuffer()
    tf.set_transform("odom", "base", 2 * SEC, _t(2.0))
    tf.set_transform("odom", "base", 0, _t(0.0))
    np.testing.assert_allclose(tf.lookup("odom", "base", SEC).translation, [1.0, 0, 0])
    with pytest.raises(CalibError, match="already has parent 'odom'"):
        tf.set_transform("map", "base", 0, _t())
    with pytest.raises(CalibError, match="would close a loop"):
        tf.set_transform("base", "odom", 0, _t())
    assert tf.lookup("/odom", "base", 0).translation.tolist() == [0.0, 0.0, 0.0]


def test_forget_after_keeps_static_edges_and_earlier_samples():
    buf = TfBuffer()
    buf.set_transform("base", "cam", 0, Transform(np.eye(3), np.array([0, 0, 1.0])), static=True)
    buf.set_transform("odom", "base", 10, Transform(np.eye(3), np.array([1.0, 0, 0])))
    buf.set_transform("odom", "base", 20, Transform(np.eye(3), np.array([2.0, 0, 0])))
    buf.set_transform("map", "odom", 30, Transform(np.eye(3), np.array([0, 3.0, 0])))
    buf.forget_after(15)
    assert buf.frames == {"odom", "base", "cam"}  # map → odom had samples after 15 only
    assert np.allclose(buf.lookup("base", "cam", 5).translation, [0, 0, 1.0])
    assert np.allclose(buf.lookup("odom", "base", 10).translation, [1.0, 0, 0])
    with pytest.raises(ExtrapolationError):
        buf.lookup("odom", "base", 20)  # the sample at 20 is gone
    buf.set_transform("odom", "base", 12, Transform(np.eye(3), np.array([3.0, 0, 0])))
    assert np.allclose(buf.lookup("odom", "cam", 11).translation, [2.0, 0, 1.0])
