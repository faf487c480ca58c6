"""The robot-centred social grid: geometry, rasterisation of people and goal, cost records.

Indexing is that of nav_msgs/OccupancyGrid: ``cost[row, col]`` with rows along +y and columns
along +x, cell (0, 0) at the grid origin (centre − half extent) and cell centres at
``origin + (index + 0.5) · resolution``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from costmap.errors import GridError

__all__ = ["BLUR_SIGMAS", "GRID", "INPUT_CHANNELS", "GridSpec", "SocialCostmap", "rasterize"]


@dataclass(frozen=True)
class GridSpec:
    """Size and resolution of a square grid centred on the robot.

    Attributes:
        size: cells per side.
        resolution: cell edge [m/cell].
    """

    size: int = 120
    resolution: float = 0.2

    @property
    def extent(self) -> float:
        """Edge length of the whole grid [m]."""
        return self.size * self.resolution

    def origin(self, center_xy: np.ndarray | tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """World position of the outer corner of cell (0, 0) [m]."""
        return np.asarray(center_xy, dtype=np.float64) - self.extent / 2.0

    def world_to_cell(
        self, xy: np.ndarray, center_xy: np.ndarray | tuple[float, float] = (0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cells (rows, cols) holding world points ``xy`` (n, 2) [m]; may lie outside the grid."""
        uv = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.origin(center_xy)
        ij = np.floor(uv / self.resolution).astype(np.int64)
        return ij[:, 1], ij[:, 0]

    def cell_to_world(
        self,
        rows: np.ndarray,
        cols: np.ndarray,
        center_xy: np.ndarray | tuple[float, float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Centres (n, 2) [m] of cells (rows, cols)."""
        rows = np.asarray(rows, dtype=np.float64).reshape(-1)
        cols = np.asarray(cols, dtype=np.float64).reshape(-1)
        o = self.origin(center_xy)
        return np.stack(
            [o[0] + (cols + 0.5) * self.resolution, o[1] + (rows + 0.5) * self.resolution], axis=1
        )

    def contains(
        self, xy: np.ndarray, center_xy: np.ndarray | tuple[float, float] = (0.0, 0.0)
    ) -> np.ndarray:
        """Boolean mask (n,): which points fall in a cell of the grid."""
        r, c = self.world_to_cell(xy, center_xy)
        return (r >= 0) & (r < self.size) & (c >= 0) & (c < self.size)


GRID = GridSpec()


def _splat(channel: np.ndarray, xy: np.ndarray, spec: GridSpec) -> None:
    """Add points bilinearly between the four nearest cell centres (sub-cell placement)."""
    if len(xy) == 0:
        return
    # continuous index with cell centres at integers
    u = (xy[:, 0] + spec.extent / 2.0) / spec.resolution - 0.5
    v = (xy[:, 1] + spec.extent / 2.0) / spec.resolution - 0.5
    c0 = np.floor(u).astype(np.int64)
    r0 = np.floor(v).astype(np.int64)
    fu = u - c0
    fv = v - r0
    r = np.concatenate([r0, r0, r0 + 1, r0 + 1])
    c = np.concatenate([c0, c0 + 1, c0, c0 + 1])
    w = np.concatenate([(1 - fv) * (1 - fu), (1 - fv) * fu, fv * (1 - fu), fv * fu])
    ok = (r >= 0) & (r < spec.size) & (c >= 0) & (c < spec.size)
    flat = channel.reshape(-1)  # a view: channel is a C-contiguous plane
    flat += np.bincount(r[ok] * spec.size + c[ok], weights=w[ok], minlength=flat.size)


#: Widths [m] of the Gaussian renderings of people and goal that follow the point channels.
BLUR_SIGMAS = (0.3, 0.7)
#: Channels of the network input: people and goal as points, then each blur of both.
INPUT_CHANNELS = 2 + 2 * len(BLUR_SIGMAS)


def _gauss(channel: np.ndarray, xy: np.ndarray, sigma: float, spec: GridSpec) -> None:
    """Add an unnormalised Gaussian bump (peak 1 at the exact position) per point, cut off
    3 σ (rounded up to whole cells) around the cell holding it.

    A bump is separable, so all of them together are one matrix product: the per-point row
    and column profiles (zero outside the cut-off) ``Gy.T @ Gx``.
    """
    if len(xy) == 0:
        return
    r = int(np.ceil(3.0 * sigma / spec.resolution))
    u = (xy[:, 0] + spec.extent / 2.0) / spec.resolution - 0.5  # cell centres at integers
    v = (xy[:, 1] + spec.extent / 2.0) / spec.resolution - 0.5
    cells = np.arange(spec.size)
    s2 = 2.0 * (sigma / spec.resolution) ** 2

    def profile(t: np.ndarray) -> np.ndarray:
        d = cells[None, :] - t[:, None]
        near = np.abs(cells[None, :] - np.rint(t)[:, None]) <= r
        return np.where(near, np.exp(-(d**2) / s2), 0.0)

    channel += profile(v).T @ profile(u)


def rasterize(
    people_xy: np.ndarray,
    goal_xy: np.ndarray | None,
    spec: GridSpec = GRID,
) -> np.ndarray:
    """Network input for one scene.

    Args:
        people_xy: (n, 2) positions [m] in the grid frame (robot at the origin, world axes).
        goal_xy: (2,) goal [m] in the grid frame, or None.
        spec: grid geometry.

    Returns:
        (INPUT_CHANNELS, size, size) float32. Channel 0 people, 1 goal: each point spread over
        the four nearest cell centres with bilinear weights (sum 1), clipped to [0, 1] — the
        paper's one-pixel encoding with sub-cell placement. Then, for each width in
        ``BLUR_SIGMAS``, people and goal rendered as Gaussian bumps (peak 1, overlapping bumps
        add): smooth fields whose level sets give distances to people, exact below a cell.
    """
    people = np.asarray(people_xy, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(people)):
        msg = "people positions must be finite numbers"
        raise GridError(msg)
    goal = np.zeros((0, 2))
    if goal_xy is not None:
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)
        if not np.all(np.isfinite(goal)):
            msg = "goal position must be finite numbers"
            raise GridError(msg)
    out = np.zeros((INPUT_CHANNELS, spec.size, spec.size), dtype=np.float64)
    _splat(out[0], people, spec)
    _splat(out[1], goal, spec)
    out[:2] = np.clip(out[:2], 0.0, 1.0)
    for k, sigma in enumerate(BLUR_SIGMAS):
        _gauss(out[2 + 2 * k], people, sigma, spec)
        _gauss(out[3 + 2 * k], goal, sigma, spec)
    return out.astype(np.float32)


@dataclass(frozen=True)
class SocialCostmap:
    """A social cost map in the world frame.

    Attributes:
        stamp_ns: time of the people and goal it was built from [ns].
        frame_id: world frame of ``origin_xy``.
        origin_xy: (2,) outer corner of cell (0, 0) [m].
        resolution: [m/cell].
        cost: (size, size) float32 in [0, 1], indexed ``cost[row, col]`` (row along +y).
    """

    stamp_ns: int
    frame_id: str
    origin_xy: np.ndarray
    resolution: float
    cost: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin_xy, dtype=np.float64)
        if origin.shape != (2,):
            msg = f"origin_xy: expected shape (2,), got {origin.shape}"
            raise GridError(msg)
        cost = np.asarray(self.cost, dtype=np.float32)
        if cost.ndim != 2 or cost.shape[0] != cost.shape[1]:
            msg = f"cost: expected a square (n, n) array, got shape {cost.shape}"
            raise GridError(msg)
        if not np.all(np.isfinite(cost)) or cost.min(initial=0) < 0 or cost.max(initial=0) > 1:
            msg = "cost: values must be finite and in [0, 1]"
            raise GridError(msg)
        if self.resolution <= 0:
            msg = f"resolution must be positive, got {self.resolution}"
            raise GridError(msg)
        object.__setattr__(self, "origin_xy", origin)
        object.__setattr__(self, "cost", cost)

    def to_occupancy_values(self) -> np.ndarray:
        """OccupancyGrid ``data`` (row-major) as int8 0..100 (rounded)."""
        return np.rint(self.cost * 100.0).astype(np.int8).reshape(-1)
