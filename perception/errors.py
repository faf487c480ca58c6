"""Exceptions of the perception package."""

from __future__ import annotations

__all__ = ["DetectorOptionError", "DeviceError", "PerceptionError", "WeightsError"]


class PerceptionError(Exception):
    """Base class of every error raised by ``perception``."""


class DetectorOptionError(PerceptionError, ValueError):
    """A detector option is wrong: a precision, a backend, a size (a ValueError too)."""


class WeightsError(PerceptionError):
    """Detector weights are missing, unreadable or not the expected file."""


class DeviceError(PerceptionError):
    """The device a detector is to run on is not there (no CUDA GPU, or a runtime without it)."""
