"""Vectorised 2-D geometry used by labels and success criteria (all lengths in metres)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = [
    "convex_region",
    "densify",
    "inside_convex",
    "path_enters_region",
    "polyline_nearest",
    "region_distance",
    "segment_distance",
    "segments_cross",
]


def segment_distance(
    points: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to each segment.

    Args:
        points: (m, 2).
        a, b: (k, 2) segment ends.

    Returns:
        distance (m, k) and the clamped segment parameter t (m, k) in [0, 1] of the nearest point.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    a = np.asarray(a, dtype=np.float64).reshape(1, -1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(1, -1, 2)
    ab = b - a
    len2 = np.maximum((ab * ab).sum(-1), 1e-18)
    t = np.clip(((p - a) * ab).sum(-1) / len2, 0.0, 1.0)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(p - nearest, axis=-1), t


def polyline_nearest(points: np.ndarray, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points to a polyline and the arc length of the nearest polyline point.

    Args:
        points: (m, 2).
        vertices: (k, 2), k ≥ 1; a single vertex is a point.

    Returns:
        distance (m,) and arc length s (m,) from ``vertices[0]`` along the polyline.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    if len(v) == 1:
        d = np.linalg.norm(np.asarray(points, dtype=np.float64).reshape(-1, 2) - v[0], axis=1)
        return d, np.zeros_like(d)
    d, t = segment_distance(points, v[:-1], v[1:])
    seg_len = np.linalg.norm(v[1:] - v[:-1], axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    k = np.argmin(d, axis=1)
    rows = np.arange(len(d))
    return d[rows, k], start[k] + t[rows, k] * seg_len[k]


def convex_region(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull, counter-clockwise.

    Two points, or collinear points, give their extreme pair (a degenerate region: a segment).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) >= 3:
        try:
            hull = ConvexHull(p)
        except QhullError:
            pass
        else:
            return p[hull.vertices]
    if len(p) == 1:
        return p.copy()
    # degenerate: the two points farthest apart
    dist = np.linalg.norm(p[:, None] - p[None], axis=-1)
    i, j = np.unravel_index(np.argmax(dist), dist.shape)
    return p[[i, j]]


def inside_convex(points: np.ndarray, hull: np.ndarray, margin: float = 1e-9) -> np.ndarray:
    """Which points lie strictly inside a counter-clockwise convex polygon (by ``margin``).

    A degenerate hull (fewer than 3 vertices) has no interior: nothing is inside.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    h = np.asarray(hull, dtype=np.float64).reshape(-1, 2)
    if len(h) < 3:
        return np.zeros(len(p), dtype=bool)
    a = h
    b = np.roll(h, -1, axis=0)
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    rel = p[:, None, :] - a[None]
    cross = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]) / length
    return np.all(cross > margin, axis=1)


def region_distance(points: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Distance from points to a filled convex region (0 inside)."""
    h = np.asarray(hull, dtype=np.float64).reshape(-1, 2)
    closed = np.vstack([h, h[:1]]) if len(h) >= 3 else h
    d, _ = polyline_nearest(points, closed)
    d[inside_convex(points, h)] = 0.0
    return d


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )


def segments_cross(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether segments p[i]→q[i] (n, 2) cross the segment a→b, touching included.

    Returns a boolean (n,) mask.
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
    a = np.broadcast_to(np.asarray(a, dtype=np.float64), p.shape)
    b = np.broadcast_to(np.asarray(b, dtype=np.float64), p.shape)
    d1 = _orient(a, b, p)
    d2 = _orient(a, b, q)
    d3 = _orient(p, q, a)
    d4 = _orient(p, q, b)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0) & (d3 == 0) & (d4 == 0))


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline (k, 2) no more than ``step`` apart, vertices included."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(path) < 2:
        return path
    seg = np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / step).astype(int))
    parts = [path[i] + seg[i] * (np.arange(n[i])[:, None] / n[i]) for i in range(len(seg))]
    return np.vstack([*parts, path[-1:]])


def path_enters_region(pts: np.ndarray, hull: np.ndarray) -> bool:
    """Whether a dense path enters a convex region's interior (a 2-vertex region: crosses it)."""
    if len(hull) >= 3:
        return bool(np.any(inside_convex(pts, hull)))
    if len(hull) < 2 or len(pts) < 2:
        return False
    return bool(np.any(segments_cross(pts[:-1], pts[1:], hull[0], hull[1])))
