"""Exceptions of the perception package."""

from __future__ import annotations

__all__ = ["DeviceError", "PerceptionError", "WeightsError"]


class PerceptionError(Exception):
    """Base class of every error raised by ``perception``."""


class WeightsError(PerceptionError):
    """Detector weights are missing, unreadable or not the expected file."""


class DeviceError(PerceptionError):
    """The device a detector is to run on is not there (no CUDA GPU, or a runtime without it)."""
