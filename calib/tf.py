"""A TF buffer: static and time-interpolated dynamic transforms in a tree of frames.

Each frame has at most one parent. ``lookup(target, source, stamp_ns)`` returns the transform
that maps points expressed in ``source`` into ``target`` at that time, walking the tree through
the frames' common ancestor. Dynamic edges interpolate between the two samples around the stamp
(linear translation, slerp rotation); static edges hold for all times.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

from calib.errors import CalibError, ConnectivityError, ExtrapolationError, UnknownFrameError
from calib.transform import Transform

__all__ = ["TfBuffer"]


@dataclass
class _Edge:
    """Parent → child samples, ordered by stamp; a static edge has one sample and no times."""

    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    transforms: list[Transform] = field(default_factory=list)


def _fmt(ns: int) -> str:
    return f"{ns / 1e9:.3f} s"


class TfBuffer:
    """Transforms between frames over time.

    Args:
        cache_ns: how long dynamic samples are kept behind the newest one of their edge [ns];
            longer caches answer older lookups, at the cost of memory.
        tolerance_ns: how far before the first or after the last sample of a dynamic edge a
            lookup may still be answered (with that sample) [ns]; 0 demands bracketing samples.
    """

    def __init__(self, *, cache_ns: int = 10_000_000_000, tolerance_ns: int = 0) -> None:
        if cache_ns <= 0 or tolerance_ns < 0:
            msg = f"cache_ns must be > 0 and tolerance_ns ≥ 0, got {cache_ns}, {tolerance_ns}"
            raise CalibError(msg)
        self.cache_ns = cache_ns
        self.tolerance_ns = tolerance_ns
        self._edges: dict[str, _Edge] = {}  # keyed by child frame

    @property
    def frames(self) -> set[str]:
        """Every frame seen, parents and children."""
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def set_transform(
        self, parent: str, child: str, stamp_ns: int, transform: Transform, *, static: bool = False
    ) -> None:
        """Add the pose of ``child`` in ``parent`` (maps child points into parent).

        Raises:
            CalibError: empty or equal frame names, a child re-parented, or a loop.
        """
        parent, child = parent.lstrip("/"), child.lstrip("/")
        if not parent or not child or parent == child:
            msg = f"bad transform frames: parent {parent!r}, child {child!r}"
            raise CalibError(msg)
        edge = self._edges.get(child)
        if edge is not None and edge.parent != parent:
            msg = f"frame {child!r} already has parent {edge.parent!r}, cannot also have {parent!r}"
            raise CalibError(msg)
        if edge is None:
            if child in self._ancestors(parent):
                msg = f"transform {parent!r} → {child!r} would close a loop"
                raise CalibError(msg)
            edge = _Edge(parent, static)
            self._edges[child] = edge
        if static or edge.static:
            edge.static = True
            edge.stamps, edge.transforms = [stamp_ns], [transform]
            return
        i = bisect.bisect_left(edge.stamps, stamp_ns)
        if i < len(edge.stamps) and edge.stamps[i] == stamp_ns:
            edge.transforms[i] = transform  # same stamp again: the newer message wins
        else:
            edge.stamps.insert(i, stamp_ns)
            edge.transforms.insert(i, transform)
        cut = bisect.bisect_left(edge.stamps, edge.stamps[-1] - self.cache_ns)
        if cut:
            del edge.stamps[:cut], edge.transforms[:cut]

    def forget_after(self, stamp_ns: int) -> None:
        """Forget the dynamic samples stamped after ``stamp_ns`` (time jumped back to before
        them: they are of the old time line); edges left without samples go, static ones stay."""
        for child, edge in list(self._edges.items()):
            if edge.static:
                continue
            keep = bisect.bisect_right(edge.stamps, stamp_ns)
            del edge.stamps[keep:], edge.transforms[keep:]
            if not edge.stamps:
                del self._edges[child]

    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its parents up to the root."""
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _edge_at(self, child: str, stamp_ns: int) -> Transform:
        edge = self._edges[child]
        if edge.static:
            return edge.transforms[0]
        stamps = edge.stamps
        i = bisect.bisect_left(stamps, stamp_ns)
        if i < len(stamps) and stamps[i] == stamp_ns:
            return edge.transforms[i]
        if i == 0 or i == len(stamps):
            near = 0 if i == 0 else len(stamps) - 1
            if abs(stamps[near] - stamp_ns) <= self.tolerance_ns:
                return edge.transforms[near]
            side = "before the first" if i == 0 else "after the last"
            msg = (
                f"{edge.parent!r} → {child!r} at {_fmt(stamp_ns)} is {side} known time "
                f"(known {_fmt(stamps[0])} .. {_fmt(stamps[-1])}, tolerance "
                f"{self.tolerance_ns / 1e9:g} s)"
            )
            raise ExtrapolationError(msg)
        t0, t1 = stamps[i - 1], stamps[i]
        return Transform.interpolate(
            edge.transforms[i - 1], edge.transforms[i], (stamp_ns - t0) / (t1 - t0)
        )

    def lookup(self, target: str, source: str, stamp_ns: int) -> Transform:
        """Transform mapping points in ``source`` into ``target`` at ``stamp_ns``.

        Raises:
            UnknownFrameError: a frame never seen.
            ConnectivityError: frames in different trees.
            ExtrapolationError: a dynamic edge not known at that time (beyond tolerance).
        """
        target, source = target.lstrip("/"), source.lstrip("/")
        known = self.frames
        for name in (target, source):
            if name not in known:
                msg = f"unknown frame {name!r} (known: {', '.join(sorted(known)) or 'none'})"
                raise UnknownFrameError(msg)
        up_s = self._ancestors(source)
        up_t = self._ancestors(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            msg = (
                f"frames {source!r} (tree of {up_s[-1]!r}) and {target!r} (tree of {up_t[-1]!r}) "
                "are not connected"
            )
            raise ConnectivityError(msg)
        common_from_source = Transform.identity()
        for child in up_s[: up_s.index(common)]:
            common_from_source = self._edge_at(child, stamp_ns) @ common_from_source
        common_from_target = Transform.identity()
        for child in up_t[: up_t.index(common)]:
            common_from_target = self._edge_at(child, stamp_ns) @ common_from_target
        return common_from_target.inverse() @ common_from_source
