"""Exceptions of the tracking package."""

from __future__ import annotations

__all__ = ["TrackingError"]


class TrackingError(ValueError):
    """Base class of every error raised by ``tracking``: bad input to the tracker (time going
    backwards)."""
