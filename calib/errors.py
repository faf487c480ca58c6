"""Exceptions of the calib package."""

from __future__ import annotations

__all__ = [
    "CalibError",
    "ConnectivityError",
    "ExtrapolationError",
    "TfLookupError",
    "UnknownFrameError",
]


class CalibError(Exception):
    """Base class of every error raised by ``calib``: bad geometry or calibration input."""


class TfLookupError(CalibError):
    """A transform cannot be looked up in the TF buffer."""


class UnknownFrameError(TfLookupError):
    """A frame was never seen by the buffer."""


class ConnectivityError(TfLookupError):
    """Two frames are in trees that are not connected."""


class ExtrapolationError(TfLookupError):
    """A dynamic transform was asked for outside the times it is known at (beyond tolerance)."""
