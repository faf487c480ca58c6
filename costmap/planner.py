"""8-connected shortest paths on a social cost map (scipy.sparse.csgraph Dijkstra).

A cell is blocked when its social cost is ≥ ``obstacle_threshold`` or a person stands in it.
Lower costs make a step dearer: a step of length L between cells a and b costs
``L · (1 + cost_weight · (cost[a] + cost[b]) / 2)``. A diagonal step is refused when both cells
beside it are blocked (no corner cutting through a wall drawn on the diagonal).

The default weight is that of the planner the paper deployed, Nav2's NavFn (its "wavefront
Dijkstra"), fed our map through a StaticLayer: the layer turns a published value of 100·c into
the Nav2 cost v = 254·c, and NavFn gives a cell the cost 50 + 0.8·v (``COST_NEUTRAL``,
``COST_FACTOR`` in ``navfn.hpp``), 1 + 4.064·c times that of a free cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from costmap.errors import GridError

__all__ = ["NAVFN_COST_WEIGHT", "PlannerConfig", "blocked_cells", "plan"]

#: How much dearer than a free cell NavFn makes a cell per unit of social cost (0.8 · 254 / 50).
NAVFN_COST_WEIGHT = 0.8 * 254 / 50


@dataclass(frozen=True)
class PlannerConfig:
    """Planner parameters.

    Attributes:
        obstacle_threshold: social cost at or above which a cell is a social obstacle.
        cost_weight: how much a cell's social cost below the threshold lengthens a step; 0 makes
            the planner ignore graded costs, large values make it keep far from any cost; the
            default weighs them as Nav2's NavFn does (``NAVFN_COST_WEIGHT``).
    """

    obstacle_threshold: float = 0.5
    cost_weight: float = NAVFN_COST_WEIGHT


#: The 8 steps (row, col) in the order of their cells' flat indices: a cell's row of the graph
#: holds its neighbours in this order.
_STEPS = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))


@lru_cache(maxsize=4)
def _slots(size: int) -> tuple[np.ndarray, np.ndarray]:
    """The step graph's fixed structure: 8 entries per cell, one per step of ``_STEPS`` (a
    step out of the grid leads to the cell itself); its CSR ``indices`` and ``indptr``."""
    idx = np.arange(size * size, dtype=np.int32).reshape(size, size)
    rows, cols = np.divmod(idx, size)
    nb = np.empty((size, size, 8), dtype=np.int32)
    for k, (dr, dc) in enumerate(_STEPS):
        out = (rows + dr < 0) | (rows + dr >= size) | (cols + dc < 0) | (cols + dc >= size)
        nb[..., k] = np.where(out, idx, idx + dr * size + dc)
    return nb.ravel(), np.arange(0, 8 * size * size + 1, 8, dtype=np.int32)


def _graph(flat: np.ndarray, blocked: np.ndarray, cfg: PlannerConfig, n: int) -> csr_matrix:
    """The step graph of a flattened (n·n,) cost grid: every cell's 8 steps at fixed places
    (``_slots``), a step into or out of a ``blocked`` cell, out of the grid or cutting a
    corner weighing infinity, which Dijkstra never takes. Weights are computed per step
    direction on whole-grid slices; with the structure fixed, nothing is gathered or removed
    (half the time of building the graph of the free steps only, the same paths)."""
    cost, k_cost = flat.reshape(n, n), cfg.cost_weight * 0.5
    free = ~blocked.reshape(n, n)
    weight = np.full((n, n, 8), np.inf)
    # a step and its reverse (``_STEPS[7 - k]``) join the same two cells, beside the same two:
    # one weight for both
    for k, (dr, dc) in enumerate(_STEPS[:4]):
        a = (slice(max(0, -dr), n - max(0, dr)), slice(max(0, -dc), n - max(0, dc)))
        b = (
            slice(max(0, -dr) + dr, n - max(0, dr) + dr),
            slice(max(0, -dc) + dc, n - max(0, dc) + dc),
        )
        ok = free[a] & free[b]
        if dr and dc:  # no corner cutting: one of the two cells beside the step is free
            ok &= free[b[0], a[1]] | free[a[0], b[1]]
        length = np.sqrt(2.0) if dr and dc else 1.0
        w = np.where(ok, length * (1.0 + k_cost * (cost[a] + cost[b])), np.inf)
        weight[a[0], a[1], k] = w
        weight[b[0], b[1], 7 - k] = w
    indices, indptr = _slots(n)
    return csr_matrix((weight.ravel(), indices, indptr), shape=(n * n, n * n))


def blocked_cells(
    cost: np.ndarray, people_cells: tuple[np.ndarray, np.ndarray] | None, cfg: PlannerConfig
) -> np.ndarray:
    """Boolean (n, n): social obstacles and the cells people stand in."""
    blocked = cost >= cfg.obstacle_threshold
    if people_cells is not None:
        r, c = people_cells
        ok = (r >= 0) & (r < cost.shape[0]) & (c >= 0) & (c < cost.shape[1])
        blocked[r[ok], c[ok]] = True
    return blocked


def plan(
    cost: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    people_cells: tuple[np.ndarray, np.ndarray] | None = None,
    cfg: PlannerConfig = PlannerConfig(),
    *,
    obstacles: np.ndarray | None = None,
    nearest: bool = False,
    transient: np.ndarray | None = None,
) -> np.ndarray | None:
    """Cheapest 8-connected path from ``start`` to ``goal`` (row, col) cells.

    Args:
        cost: (n, n) social cost in [0, 1], ``cost[row, col]``.
        start, goal: (row, col) cells.
        people_cells: (rows, cols) of cells with a person (physical obstacles); outside cells are
            ignored.
        cfg: thresholds and weights.
        obstacles: (n, n) bool, further blocked cells (walls, inflated obstacles).
        nearest: when the goal cannot be reached, the path to the reachable cell nearest to it
            (straight-line distance; the cheaper path among equally near cells), as Nav2's
            planners do with a goal tolerance; the start itself when nothing nearer is reachable.
        transient: (n, n) bool, the cells of ``obstacles`` that may clear (people standing
            about). With ``nearest``, "nearest" is then the least cost to go on to the goal as
            if they were free: the robot goes as far along its way as they let it (it waits
            behind the last person of a queue, not beside its head); the straight-line distance
            decides among equals (and alone when no way goes on to the goal).

    Returns:
        (k, 2) int array of (row, col) from start to goal inclusive, or None when the goal cannot
        be reached (including a blocked start or goal; with ``nearest``, only a blocked start).
    """
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2 or cost.shape[0] != cost.shape[1]:
        msg = f"cost: expected a square (n, n) array, got shape {cost.shape}"
        raise GridError(msg)
    n = cost.shape[0]
    for name, cell in (("start", start), ("goal", goal)):
        if not (0 <= cell[0] < n and 0 <= cell[1] < n):
            msg = f"{name} cell {tuple(cell)} is outside the {n}×{n} grid"
            raise GridError(msg)
    blocked = blocked_cells(cost, people_cells, cfg)
    if obstacles is not None:
        if obstacles.shape != cost.shape:
            msg = f"obstacles: expected shape {cost.shape}, got {obstacles.shape}"
            raise GridError(msg)
        blocked |= obstacles
    blocked = blocked.ravel()
    s = int(start[0]) * n + int(start[1])
    g = int(goal[0]) * n + int(goal[1])
    if blocked[s] or (blocked[g] and not nearest):
        return None
    flat = cost.ravel()
    graph = _graph(flat, blocked, cfg, n)
    dist, pred = dijkstra(graph, directed=True, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        if not nearest:
            return None
        reach = np.flatnonzero(np.isfinite(dist))
        near = np.hypot(reach // n - int(goal[0]), reach % n - int(goal[1]))
        keys: tuple[np.ndarray, ...] = (dist[reach], near)
        if transient is not None:
            lasting = blocked & ~transient.astype(bool).ravel()
            # edge weights are symmetric: the cost from the goal is the cost to go to it
            to_go = dijkstra(_graph(flat, lasting, cfg, n), indices=g)
            keys = (*keys, to_go[reach])  # first; where nothing goes on to the goal, all inf
        g = int(reach[np.lexsort(keys)[0]])
    path = [g]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    path.reverse()
    p = np.asarray(path, dtype=np.int64)
    return np.stack([p // n, p % n], axis=1)
