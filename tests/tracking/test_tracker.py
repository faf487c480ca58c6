import math

import numpy as np
import pytest

from bags.reader import Recording
from calib.records import PersonObservation, Scan
from calib.transform import Transform
from tests.realdata import REAL
from tracking.clearing import ClearingConfig, view_spots
from tracking.tracker import CONFIRMED, MEMORY, TENTATIVE, Tracker, TrackerConfig, TrackingError

MS = 1_000_000
COV = np.eye(2) * 0.05**2
ORIGIN = Transform.identity()


def obs(ns, x, y, cov=COV):
    return PersonObservation(ns, np.array([x, y]), cov)


def scan(ns, ranges, angle_min=-math.pi / 2, span=math.pi):
    r = np.asarray(ranges, np.float32)
    return Scan(ns, "laser", angle_min, span / (len(r) - 1), r, 0.05, 25.0)


def confirmed_at(tracker, x, y, frames=5, t0=0):
    """Observe a still person for ``frames`` frames at 10 Hz; return the next stamp."""
    for k in range(frames):
        tracker.update(t0 + k * 100 * MS, [obs(t0 + k * 100 * MS, x, y)])
    return t0 + frames * 100 * MS


def make_memory(tracker, x, y):
    """A confirmed track at (x, y) that has then been unseen long enough to be a memory."""
    t = confirmed_at(tracker, x, y)
    for k in range(6):
        tracker.update(t + k * 100 * MS)
    (track,) = tracker.tracks()
    assert track.state == MEMORY
    return track, t + 6 * 100 * MS


def test_constant_velocity_target_is_followed():
    rng = np.random.default_rng(0)
    tr = Tracker()
    v = np.array([1.0, 0.5])
    for k in range(30):
        ns = k * 100 * MS
        xy = np.array([1.0, 2.0]) + v * k * 0.1 + rng.normal(0, 0.03, 2)
        tracks = tr.update(ns, [obs(ns, *xy)])
    (t,) = tracks
    assert t.state == CONFIRMED and t.id == 1
    np.testing.assert_allclose(t.vxy, v, atol=0.15)
    np.testing.assert_allclose(t.xy, [1.0 + 2.9, 2.0 + 1.45], atol=0.08)


def test_confirmation_needs_three_hits_and_tentative_tracks_die():
    tr = Tracker()
    assert [t.state for t in tr.update(0, [obs(0, 1, 1)])] == [TENTATIVE]
    tr.update(100 * MS, [obs(100 * MS, 1, 1)])
    assert [t.state for t in tr.update(200 * MS, [obs(200 * MS, 1, 1)])] == [CONFIRMED]
    # a one-frame ghost is tentative, then gone after two misses
    ghosts = tr.update(300 * MS, [obs(300 * MS, 1, 1), obs(300 * MS, 5, 5)])
    assert {t.id: t.state for t in ghosts} == {1: CONFIRMED, 2: TENTATIVE}
    tr.update(400 * MS, [obs(400 * MS, 1, 1)])
    assert [t.id for t in tr.update(500 * MS, [obs(500 * MS, 1, 1)])] == [1]
    # ids are never reused
    assert [t.id for t in tr.update(600 * MS, [obs(600 * MS, 1, 1), obs(600 * MS, 5, 5)])] == [1, 3]


def test_frames_of_short_reach_do_not_count_far_people_missed():
    # full-size detection every 3rd frame sees a far person (8 m) and a near one (2 m); the
    # fast frames between reach 6 m and see only the near one
    tr = Tracker()
    reach = (np.zeros(2), 6.0)
    for k in range(7):
        ns = k * 100 * MS
        seen = [obs(ns, 2, 0)] + ([obs(ns, 8, 0)] if k % 3 == 0 else [])
        tracks = tr.update(ns, seen, reach=None if k % 3 == 0 else reach)
        if k == 2:  # two fast frames without the far person: not dead, still tentative
            assert [(t.id, t.state) for t in tracks] == [(1, CONFIRMED), (2, TENTATIVE)]
    # three full-size hits confirm it
    assert [(t.id, t.state) for t in tracks] == [(1, CONFIRMED), (2, CONFIRMED)]
    # a second of fast frames without it: unseen, but never missed, so not a memory yet
    for k in range(7, 17):
        tracks = tr.update(k * 100 * MS, [obs(k * 100 * MS, 2, 0)], reach=reach)
    assert [t.state for t in tracks] == [CONFIRMED, CONFIRMED]
    # a full-size frame that misses it: unseen for over memory_after, it becomes a memory
    tracks = tr.update(1700 * MS, [obs(1700 * MS, 2, 0)])
    assert [t.state for t in tracks] == [CONFIRMED, MEMORY]
    # a fast frame's observation beyond its reach is not used: it starts no track
    tracks = tr.update(1800 * MS, [obs(1800 * MS, 2, 0), obs(1800 * MS, 8, 3)], reach=reach)
    assert [t.state for t in tracks] == [CONFIRMED, MEMORY]
    # without the reach, the same fast frames kill the far person's tentative track
    tr = Tracker()
    for k in range(3):
        ns = k * 100 * MS
        tracks = tr.update(ns, [obs(ns, 2, 0)] + ([obs(ns, 8, 0)] if k == 0 else []))
    assert [t.id for t in tracks] == [1]
    # a near person missed in a fast frame is counted missed
    tr = Tracker()
    tr.update(0, [obs(0, 2, 0)])
    tr.update(100 * MS, [], reach=reach)
    assert tr.update(200 * MS, [], reach=reach) == []


def test_frames_that_see_only_beyond_a_range_do_not_count_near_people_missed():
    # the full size on the far people's rows only (every 2nd frame) claims people from 6 m on
    tr = Tracker()
    far_rows, fast = (np.zeros(2), math.inf, 6.0), (np.zeros(2), 6.0)
    for k in range(20):
        ns = k * 100 * MS
        full = k % 2 == 0
        seen = [obs(ns, 8, 0)] if full else [obs(ns, 2, 0)]
        tracks = tr.update(ns, seen, reach=far_rows if full else fast)
    # each seen by its own passes only, never missed by the other's: both confirmed
    assert [(t.id, t.state, t.xy.round(3).tolist()) for t in tracks] == [
        (1, CONFIRMED, [8.0, 0.0]),
        (2, CONFIRMED, [2.0, 0.0]),
    ]
    # an observation nearer than the range is not used: it starts no track
    tracks = tr.update(2000 * MS, [obs(2000 * MS, 8, 0), obs(2000 * MS, 3, 3)], reach=far_rows)
    assert [t.id for t in tracks] == [1, 2]
    # a far pass that misses the far person counts it missed; a fast pass would not have
    for k in range(21, 40, 2):
        tracks = tr.update(k * 100 * MS, [], reach=far_rows)
    assert [t.state for t in tracks] == [MEMORY, CONFIRMED]


def test_two_people_crossing_keep_their_ids():
    tr = Tracker()
    for k in range(41):
        ns = k * 100 * MS
        s = 0.1 * k  # A walks (s, s), B walks (s, 4 - s): they meet at (2, 2) after 2 s
        a, b = obs(ns, s, s), obs(ns, s, 4.0 - s)
        tracks = tr.update(ns, [a, b] if k % 2 else [b, a])  # the order carries no identity
    by_id = {t.id: t.xy for t in tracks}
    assert set(by_id) == {1, 2}
    first = 1 if k % 2 == 0 else 2  # id 1 went to the first observation of frame 0 (B)
    np.testing.assert_allclose(by_id[first], [4.0, 0.0], atol=0.05)
    np.testing.assert_allclose(by_id[3 - first], [4.0, 4.0], atol=0.05)


def test_empty_frames_keep_predicting():
    tr = Tracker()
    for k in range(5):
        tr.update(k * 100 * MS, [obs(k * 100 * MS, 0.1 * k, 0.0)])
    before = tr.tracks()[0]
    (coasting,) = tr.update(700 * MS)
    assert coasting.state == CONFIRMED
    assert coasting.xy[0] > before.xy[0] + 0.1  # kept moving at ≈ 1 m/s
    assert np.trace(coasting.cov) > np.trace(before.cov)


def test_memory_stays_where_the_person_was_last_seen():
    tr = Tracker()
    for k in range(5):
        tr.update(k * 100 * MS, [obs(k * 100 * MS, 1.0 + 0.1 * k, 0.0)])
    last = tr.tracks()[0].xy
    for k in range(5, 40):
        (t,) = tr.update(k * 100 * MS)
    assert t.state == MEMORY and t.id == 1
    np.testing.assert_allclose(t.xy, last)  # no constant-velocity drift
    np.testing.assert_allclose(t.vxy, [0.0, 0.0])


def test_memory_kept_when_the_scan_returns_an_obstacle_at_it():
    tr = Tracker()
    track, ns = make_memory(tr, 3.0, 0.0)
    ranges = np.full(181, 10.0)
    ranges[85:96] = 2.85  # legs at 3 m, straight ahead
    assert [t.id for t in tr.update(ns, scan=scan(ns, ranges), world_from_laser=ORIGIN)] == [
        track.id
    ]


def test_memory_kept_outside_the_scans_field_of_view():
    tr = Tracker()
    track, ns = make_memory(tr, 0.0, 3.0)  # at +90°
    s = scan(ns, np.full(91, 10.0), angle_min=-math.pi / 4, span=math.pi / 2)  # ±45°
    assert [t.id for t in tr.update(ns, scan=s, world_from_laser=ORIGIN)] == [track.id]


def test_memory_kept_in_the_shadow_of_a_nearer_return():
    tr = Tracker()
    _, ns = make_memory(tr, 3.0, 0.0)
    ranges = np.full(181, 10.0)
    ranges[80:101] = 1.5  # someone standing in front
    assert len(tr.update(ns, scan=scan(ns, ranges), world_from_laser=ORIGIN)) == 1


def test_memory_removed_by_the_first_scan_that_sees_past_it():
    tr = Tracker()
    track, ns = make_memory(tr, 3.0, 0.0)
    laser = Transform(np.eye(3), np.array([0.0, 0.0, 0.3]))
    assert tr.update(ns, scan=scan(ns, np.full(181, 10.0)), world_from_laser=laser) == []
    assert tr.cleared == [(track.id, ns)]


def test_memory_is_reidentified_with_its_id():
    tr = Tracker()
    track, ns = make_memory(tr, 3.0, 0.0)
    (again,) = tr.update(ns + 3000 * MS, [obs(ns + 3000 * MS, 3.2, 0.1)])
    assert again.id == track.id and again.state == CONFIRMED


def test_camera_alone_never_deletes_a_memory():
    tr = Tracker()
    track, ns = make_memory(tr, 3.0, 0.0)
    for k in range(200):  # 20 s of frames with nobody seen
        tracks = tr.update(ns + k * 100 * MS, [obs(ns + k * 100 * MS, -4.0, 0.0)] if k % 3 else [])
    assert track.id in {t.id for t in tracks}


def test_optional_maximum_age():
    tr = Tracker(TrackerConfig(max_memory_age=2.0))
    _, ns = make_memory(tr, 3.0, 0.0)
    assert tr.update(ns + 1000 * MS)
    assert tr.update(ns + 2000 * MS) == []


def test_time_going_backwards_is_refused():
    tr = Tracker()
    tr.update(1000 * MS)
    with pytest.raises(TrackingError, match="backwards"):
        tr.update(999 * MS)


def test_reset_forgets_tracks_and_time_but_not_ids_or_clearings():
    tr = Tracker()
    make_memory(tr, 2.0, 0.0)
    tr.cleared.append((1, 5 * MS))  # as if the lidar had removed one
    tr.reset()
    assert tr.tracks() == [] and tr.stamp_ns is None
    t = confirmed_at(tr, 3.0, 1.0, t0=0)  # time starts again: no "backwards" error
    (track,) = tr.tracks()
    assert track.id == 2 and track.state == CONFIRMED  # a new id, never 1 again
    assert tr.cleared == [(1, 5 * MS)] and t == 500 * MS


def test_spot_view_hand_computed():
    ranges = np.full(181, 10.0)  # 1° steps over ±90°
    ranges[90] = np.nan  # the ray straight ahead returned nothing usable
    s = scan(0, ranges)
    cfg = ClearingConfig(radius=0.3, margin=0.3)
    view = view_spots(s, ORIGIN, np.array([[3.0, 0.0], [1.5, 2.598], [0.0, 3.0], [9.8, 0.0]]), cfg)
    # ahead: one ray unknown → not free; +60°: free; +90°: the rays around it leave the field of
    # view; 9.8 m: no ray reaches 0.3 m past it
    assert view.free.tolist() == [False, True, False, False]
    assert view.in_view.tolist() == [True, True, False, True]
    # inf means no return within range: the ray went on
    s = scan(0, np.full(181, np.inf))
    assert view_spots(s, ORIGIN, np.array([[3.0, 0.0]]), cfg).free.tolist() == [True]


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real not present")
def test_real_scans_clear_free_space_and_keep_returns():
    with Recording(
        [REAL / "leg_tracker_demo_stationary_simple_environment.bag"], require_camera=False
    ) as rec:
        scans = [s for i, s in enumerate(rec.scans()) if i % 100 == 0]
    cfg = ClearingConfig()
    checked_free = checked_kept = 0
    for s in scans:
        ang, r, ok = s.angles, s.ranges, s.valid
        spots_free, spots_hit = [], []
        for i in range(20, len(r) - 20, 25):
            if not ok[i] or r[i] < 1.0:
                continue
            # on a real return: the point the ray hit
            spots_hit.append([r[i] * math.cos(ang[i]), r[i] * math.sin(ang[i])])
            # in free space: well in front of every return around that direction
            window = r[i - 20 : i + 21]
            if np.all(ok[i - 20 : i + 21]):
                d = float(window.min()) - 0.8
                if d > 1.0:
                    spots_free.append([d * math.cos(ang[i]), d * math.sin(ang[i])])
        if spots_hit:
            assert not view_spots(s, ORIGIN, np.array(spots_hit), cfg).free.any()
            checked_kept += len(spots_hit)
        if spots_free:
            assert view_spots(s, ORIGIN, np.array(spots_free), cfg).free.all()
            checked_free += len(spots_free)
    assert checked_free >= 10 and checked_kept >= 50


def test_a_memory_beside_a_seen_track_is_merged_into_the_older_id():
    # the same person seen 0.3 m away: outside the memory's gate at first (a new track) …
    tr2 = Tracker(TrackerConfig(gate_probability=0.5, memory_growth=0.0))
    track, ns = make_memory(tr2, 3.0, 0.0)
    for k in range(4):
        tracks = tr2.update(ns + k * 100 * MS, [obs(ns + k * 100 * MS, 3.3, 0.0)])
    # … confirmed next to the memory: one person, who keeps the older id
    assert [(t.id, t.state) for t in tracks] == [(track.id, CONFIRMED)]
    np.testing.assert_allclose(tracks[0].xy, [3.3, 0.0], atol=0.05)


def test_batched_update_equals_filterpy():
    from filterpy.kalman import KalmanFilter

    from tracking.tracker import _update_batch

    rng = np.random.default_rng(3)
    mine, ref, obs_list = [], [], []
    for _ in range(4):
        x = rng.normal(size=4)
        A = rng.normal(size=(4, 4))
        P = A @ A.T + np.eye(4)
        pair = []
        for _ in range(2):
            kf = KalmanFilter(dim_x=4, dim_z=2)
            kf.x, kf.P = x.copy(), P.copy()
            kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
            pair.append(kf)
        B = rng.normal(size=(2, 2))
        o = PersonObservation(0, rng.normal(size=2), B @ B.T + np.eye(2) * 0.1)
        mine.append(pair[0])
        ref.append(pair[1])
        obs_list.append(o)
    _update_batch(mine, obs_list)
    for kf, o in zip(ref, obs_list):
        kf.update(o.xy, R=o.cov)
    for a, b in zip(mine, ref):
        np.testing.assert_allclose(a.x, b.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(a.P, b.P, rtol=1e-10, atol=1e-12)


def test_a_second_detection_of_a_confirmed_person_starts_no_track():
    tr = Tracker()
    t = confirmed_at(tr, 5.0, 0.0)
    # two boxes of the one person in a frame: the second observation, 0.2 m off, is dropped
    for k in range(4):
        ns = t + k * 100 * MS
        tracks = tr.update(ns, [obs(ns, 5.0, 0.0), obs(ns, 5.2, 0.0)])
    assert [(x.id, x.state) for x in tracks] == [(1, CONFIRMED)]
    # someone 0.5 m away is a person of their own
    for k in range(4, 8):
        ns = t + k * 100 * MS
        tracks = tr.update(ns, [obs(ns, 5.0, 0.0), obs(ns, 5.5, 0.0)])
    assert [x.state for x in tracks] == [CONFIRMED, CONFIRMED] and tracks[0].id == 1
    np.testing.assert_allclose(tracks[1].xy, [5.5, 0.0], atol=0.05)
