"""Exceptions of the costmap package."""

from __future__ import annotations

__all__ = ["CostmapError", "GridError", "ModelError", "SceneError", "TrainingError"]


class CostmapError(Exception):
    """Base class of every error raised by ``costmap``."""


class GridError(CostmapError):
    """A grid, raster or cost record is malformed."""


class SceneError(CostmapError):
    """A scene (people and goal) is malformed or cannot be generated."""


class TrainingError(CostmapError, ValueError):
    """A training option or run state is wrong (a ValueError too, as before it had a class)."""


class ModelError(CostmapError):
    """Weights are missing, corrupt or do not match the architecture."""
