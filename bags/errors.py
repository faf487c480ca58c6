"""Exceptions of the bags package."""

from __future__ import annotations

__all__ = ["BagError", "DecodeError"]


class BagError(Exception):
    """A recording cannot be read or written (missing, corrupt, no usable topics)."""


class DecodeError(BagError):
    """One message is malformed; callers skip it and count the reason."""
