"""Multi-person tracking in the world frame with lidar-cleared occlusion memory.

One filterpy ``KalmanFilter`` per track, state (x, y, vx, vy), constant velocity, predicted by the
real time between stamps. Observations are assigned with the Hungarian method on the squared
Mahalanobis distance, gated by a chi-square quantile.

Life cycle: a new observation starts a **tentative** track; ``confirm_hits`` hits within the last
``confirm_window`` frames make it **confirmed**; a tentative track missed ``tentative_misses``
frames in a row dies. A confirmed track unseen for ``memory_after`` seconds (and missed at least
once by a detection pass that reaches it) becomes a **memory**: it goes back to where it was last
seen, with zero velocity, and stays there (its position
uncertainty grows by ``memory_growth``, so a person who moved a little while hidden is still
re-associated and keeps their id). Only the lidar removes a memory: when a scan sees its spot
free (``tracking.clearing``). ``max_memory_age`` (off by default) is the only other way out; the
camera never deletes a memory.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from calib.records import PersonObservation, Scan
from calib.transform import Transform
from tracking.clearing import ClearingConfig, view_spots
from tracking.errors import TrackingError

__all__ = ["CONFIRMED", "MEMORY", "TENTATIVE", "Track", "Tracker", "TrackerConfig", "TrackingError"]

TENTATIVE, CONFIRMED, MEMORY = "tentative", "confirmed", "memory"
SEC = 1e9


@dataclass(frozen=True)
class Track:
    """A tracked person.

    Attributes:
        id: unique within a tracker, never reused.
        xy: (2,) position [m], world frame.
        vxy: (2,) velocity [m/s] (zero for memories).
        cov: (2, 2) position covariance [m²].
        state: ``tentative``, ``confirmed`` or ``memory``.
        last_seen_ns: stamp of the last observation assigned to it [ns].
    """

    id: int
    xy: np.ndarray
    vxy: np.ndarray
    cov: np.ndarray
    state: str
    last_seen_ns: int


def _within(
    reach: tuple[np.ndarray, float] | tuple[np.ndarray, float, float] | None,
) -> Callable[[np.ndarray], bool] | None:
    """Whether a point (2,) lies within a detection pass's reach (``Tracker.update``)."""
    if reach is None:
        return None
    center, far = reach[0], reach[1]
    near = reach[2] if len(reach) == 3 else 0.0

    def within(xy: np.ndarray) -> bool:
        return near <= float(np.linalg.norm(xy - center)) <= far

    return within


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters.

    Attributes:
        accel_noise: white-acceleration spectral density of the constant-velocity model
            [m²/s³]: how quickly a walking person may change velocity.
        init_speed_sigma: velocity uncertainty of a new track [m/s].
        gate_probability: chi-square gate (2 degrees of freedom) on the Mahalanobis distance.
        confirm_hits, confirm_window: hits needed within the last frames to confirm a track.
        tentative_misses: consecutive misses that kill a tentative track.
        memory_after: seconds unseen after which a confirmed track becomes a memory [s].
        memory_growth: growth of a memory's position variance [m²/s], capped at
            ``memory_max_var`` [m²].
        max_memory_age: seconds after which a memory is dropped anyway; None keeps it until the
            lidar clears it.
        min_separation: two people cannot stand closer than this [m]: a memory that close to
            a track seen in this frame is the same person, and the two are merged (the older
            id survives with the seen track's state).
        duplicate_radius: a tentative track this close to a confirmed one [m] is a second
            detection of that person (two boxes of one person), and is dropped.
        clearing: when the lidar sees a memory's spot free.
    """

    accel_noise: float = 0.3
    init_speed_sigma: float = 1.0
    gate_probability: float = 0.99
    confirm_hits: int = 3
    confirm_window: int = 5
    tentative_misses: int = 2
    memory_after: float = 0.5
    memory_growth: float = 0.01
    memory_max_var: float = 0.09
    max_memory_age: float | None = None
    min_separation: float = 0.4
    duplicate_radius: float = 0.25
    clearing: ClearingConfig = ClearingConfig()


@dataclass
class _Tracked:
    id: int
    kf: KalmanFilter
    state: str
    last_seen_ns: int
    hits: deque = field(default_factory=lambda: deque(maxlen=5))
    misses: int = 0
    seen_x: np.ndarray | None = None  # the state after the last update
    seen_cov: np.ndarray | None = None


def _update_batch(filters: list[KalmanFilter], obs: list[PersonObservation]) -> None:
    """``KalmanFilter.update(z, R)`` of each filter with its observation, in one batched step.

    The same equations as filterpy's (H = [I 0], Joseph-form covariance), written back into the
    filters (``x``, ``P``, ``x_post``, ``P_post``); a test checks it against filterpy.
    """
    if not filters:
        return
    X = np.array([f.x for f in filters])  # (n, 4)
    P = np.array([f.P for f in filters])  # (n, 4, 4)
    Z = np.array([o.xy for o in obs])
    R = np.array([o.cov for o in obs])
    PHt = P[:, :, :2]  # P Hᵀ
    S = P[:, :2, :2] + R
    K = PHt @ np.linalg.inv(S)  # (n, 4, 2)
    X = X + (K @ (Z - X[:, :2])[:, :, None])[:, :, 0]
    I_KH = np.broadcast_to(np.eye(4), P.shape).copy()
    I_KH[:, :, :2] -= K
    P = I_KH @ P @ I_KH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
    for f, x, p in zip(filters, X, P):
        f.x, f.P = x, p
        f.x_post, f.P_post = x.copy(), p.copy()


class Tracker:
    """Turns observations and scans into tracks; call ``update`` once per frame, in time order."""

    def __init__(self, cfg: TrackerConfig = TrackerConfig()) -> None:
        self.cfg = cfg
        self._gate = float(chi2.ppf(cfg.gate_probability, df=2))
        self._ids = itertools.count(1)
        self._tracks: list[_Tracked] = []
        self._stamp_ns: int | None = None
        self.cleared: list[tuple[int, int]] = []  # (id, stamp_ns) of memories the lidar removed

    @property
    def stamp_ns(self) -> int | None:
        return self._stamp_ns

    def reset(self) -> None:
        """Forget every track and the time (the clock jumped back); new tracks take new ids
        (never one used before) and the record of cleared memories is kept."""
        self._tracks = []
        self._stamp_ns = None

    def _new(self, obs: PersonObservation) -> _Tracked:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([obs.xy[0], obs.xy[1], 0.0, 0.0])
        kf.P = np.zeros((4, 4))
        kf.P[:2, :2] = obs.cov
        kf.P[2:, 2:] = np.eye(2) * self.cfg.init_speed_sigma**2
        kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        t = _Tracked(next(self._ids), kf, TENTATIVE, obs.stamp_ns)
        t.hits = deque([True], maxlen=self.cfg.confirm_window)
        t.seen_x, t.seen_cov = kf.x.copy(), kf.P.copy()
        return t

    def _predict(self, dt: float) -> None:
        """Constant-velocity prediction of every moving track by ``dt`` seconds (batched: the
        same F and Q for all, written back into each filter); memories only grow uncertain."""
        if dt <= 0 or not self._tracks:
            return
        moving = [t for t in self._tracks if t.state != MEMORY]
        for t in self._tracks:
            if t.state == MEMORY:
                P = t.kf.P
                growth = self.cfg.memory_growth * dt
                for i in (0, 1):
                    P[i, i] = min(P[i, i] + growth, max(P[i, i], self.cfg.memory_max_var))
        if not moving:
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.cfg.accel_noise
        Q1 = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * q
        Q = np.zeros((4, 4))
        Q[np.ix_([0, 2], [0, 2])] = Q1
        Q[np.ix_([1, 3], [1, 3])] = Q1
        X = np.array([t.kf.x for t in moving]) @ F.T
        P = F @ np.array([t.kf.P for t in moving]) @ F.T + Q
        for t, x, p in zip(moving, X, P):
            t.kf.x, t.kf.P = x, p
            t.kf.x_prior, t.kf.P_prior = x.copy(), p.copy()

    def _cost(self, obs: Sequence[PersonObservation]) -> tuple[np.ndarray, np.ndarray]:
        """Squared Mahalanobis distances and negative log-likelihoods (tracks × observations,
        up to a constant), all pairs at once."""
        x = np.array([t.kf.x[:2] for t in self._tracks])
        P = np.array([t.kf.P[:2, :2] for t in self._tracks])
        z = np.array([o.xy for o in obs])
        R = np.array([o.cov for o in obs])
        S = P[:, None] + R[None]  # (T, O, 2, 2)
        d = z[None] - x[:, None]  # (T, O, 2)
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        det = a * c - b * b
        d2 = (c * d[..., 0] ** 2 - 2 * b * d[..., 0] * d[..., 1] + a * d[..., 1] ** 2) / det
        return d2, d2 + np.log(det)

    def update(
        self,
        stamp_ns: int,
        observations: Sequence[PersonObservation] = (),
        scan: Scan | None = None,
        world_from_laser: Transform | None = None,
        reach: tuple[np.ndarray, float] | tuple[np.ndarray, float, float] | None = None,
    ) -> list[Track]:
        """Advance to ``stamp_ns``, assign ``observations``, clear memories the scan sees free.

        Args:
            stamp_ns: the frame's stamp [ns]; must not go backwards.
            observations: people seen in this frame (world frame).
            scan: the scan nearest in time, or None.
            world_from_laser: pose of the scanner at the scan's stamp (needed with ``scan``).
            reach: (camera position (2,), range [m][, nearest range [m]]) when this frame's
                detector finds people reliably only that near (and no nearer than the third
                entry): unmatched tracks outside are not counted missed, and observations
                outside are not used.

        Returns:
            Every live track after the update (tentative ones included).

        Raises:
            TrackingError: ``stamp_ns`` is earlier than the previous one.
        """
        if self._stamp_ns is not None and stamp_ns < self._stamp_ns:
            msg = f"time went backwards: {stamp_ns} after {self._stamp_ns} ns"
            raise TrackingError(msg)
        dt = 0.0 if self._stamp_ns is None else (stamp_ns - self._stamp_ns) / SEC
        self._stamp_ns = stamp_ns
        self._predict(dt)
        obs = list(observations)
        within = _within(reach)
        if within is not None:  # out of its reach the detector is unreliable: not used
            obs = [o for o in obs if within(o.xy)]
        assigned: dict[int, int] = {}
        if self._tracks and obs:
            # gate on the Mahalanobis distance, assign by likelihood (d² + ln det S): an
            # uncertain track (a memory) must not win an observation a certain one explains
            d2, nll = self._cost(obs)
            ok = d2 <= self._gate
            big = float(np.abs(nll[ok]).max(initial=0.0)) * 10 + 1e3
            rows, cols = linear_sum_assignment(np.where(ok, nll, big))
            assigned = {int(r): int(c) for r, c in zip(rows, cols) if ok[r, c]}
        for i, t in enumerate(self._tracks):
            if i not in assigned:
                if within is not None and not within(t.kf.x[:2]):
                    continue  # out of this detector's reach: neither a hit nor a miss
                t.hits.append(False)
                t.misses += 1
        hit = [(self._tracks[i], obs[j]) for i, j in assigned.items()]
        _update_batch([t.kf for t, _ in hit], [o for _, o in hit])
        for t, _ in hit:
            if t.state == MEMORY:  # seen again: back to life from where it was remembered
                t.state = CONFIRMED
            t.hits.append(True)
            t.misses = 0
            t.last_seen_ns = stamp_ns
            t.seen_x, t.seen_cov = t.kf.x.copy(), t.kf.P.copy()
        taken = set(assigned.values())
        self._tracks += [self._new(o) for j, o in enumerate(obs) if j not in taken]
        self._life_cycle(stamp_ns)
        if scan is not None and world_from_laser is not None:
            self._clear(scan, world_from_laser)
        return self.tracks()

    def _life_cycle(self, stamp_ns: int) -> None:
        cfg = self.cfg
        keep = []
        for t in self._tracks:
            if t.state == TENTATIVE:
                if sum(t.hits) >= cfg.confirm_hits:
                    t.state = CONFIRMED
                elif t.misses >= cfg.tentative_misses:
                    continue
            if (
                t.state == CONFIRMED
                and t.misses > 0  # missed by a detector that could see it, not just unseen
                and (stamp_ns - t.last_seen_ns) / SEC >= cfg.memory_after
            ):
                t.state = MEMORY
                assert t.seen_x is not None and t.seen_cov is not None  # confirmed: updated
                t.kf.x = t.seen_x.copy()
                t.kf.x[2:] = 0.0
                t.kf.P = t.seen_cov.copy()
            if (
                t.state == MEMORY
                and cfg.max_memory_age is not None
                and (stamp_ns - t.last_seen_ns) / SEC > cfg.max_memory_age
            ):
                continue
            keep.append(t)
        self._tracks = self._merge(keep, stamp_ns)

    def _merge(self, tracks: list[_Tracked], stamp_ns: int) -> list[_Tracked]:
        seen = [t for t in tracks if t.state == CONFIRMED and t.last_seen_ns == stamp_ns]
        gone: set[int] = set()
        for m in (t for t in tracks if t.state == MEMORY):
            for s in seen:
                if (
                    s.id in gone
                    or np.linalg.norm(m.kf.x[:2] - s.kf.x[:2]) >= self.cfg.min_separation
                ):
                    continue
                if m.id < s.id:  # the memory is the older track: it lives on, seen again
                    m.kf, m.state, m.hits, m.misses = s.kf, CONFIRMED, s.hits, 0
                    m.last_seen_ns, m.seen_x, m.seen_cov = s.last_seen_ns, s.seen_x, s.seen_cov
                    gone.add(s.id)
                else:
                    gone.add(m.id)
                break
        # a new track on top of a person already tracked is a second detection of them
        known = [t for t in tracks if t.state == CONFIRMED and t.id not in gone]
        for t in tracks:
            if t.state == TENTATIVE and any(
                np.linalg.norm(t.kf.x[:2] - k.kf.x[:2]) < self.cfg.duplicate_radius for k in known
            ):
                gone.add(t.id)
        return [t for t in tracks if t.id not in gone]

    def _clear(self, scan: Scan, world_from_laser: Transform) -> None:
        memories = [t for t in self._tracks if t.state == MEMORY]
        if not memories:
            return
        spots = np.array([t.kf.x[:2] for t in memories])
        view = view_spots(scan, world_from_laser, spots, self.cfg.clearing)
        gone = {t.id for t, free in zip(memories, view.free) if free}
        self.cleared += [(i, scan.stamp_ns) for i in sorted(gone)]
        self._tracks = [t for t in self._tracks if t.id not in gone]

    def tracks(self) -> list[Track]:
        """Live tracks, in order of creation."""
        return [
            Track(
                t.id,
                t.kf.x[:2].copy(),
                t.kf.x[2:].copy(),
                t.kf.P[:2, :2].copy(),
                t.state,
                t.last_seen_ns,
            )
            for t in self._tracks
        ]
