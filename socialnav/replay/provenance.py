"""What a replay's outputs were made from, so that a re-run keeps only its own finished work.

``replay_recording`` writes a ``provenance`` block into each ``summary.json``: the socialnav
version, every input file of the recording (its name, size and modification time), a digest of
the configuration that shapes the outputs, and the sha256 of the detector's and the social
network's weights (and of a calibration file). ``run_replays`` skips a recording only when its
summary's block equals the one it would write now; any difference names what changed and the
recording is replayed again. A ``summary.json`` that is not one of ours (not JSON, not an
object, no frames) is refused: it is not overwritten without ``--force``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from socialnav.config import Config
from socialnav.errors import SocialnavError

__all__ = ["ForeignSummaryError", "change", "provenance", "read_summary"]

#: Config fields that change how fast a replay runs or where its extras go, not its outputs.
_NOT_OUTPUTS = frozenset({"threads", "rerun", "rerun_depth", "max_wait_ms"})


class ForeignSummaryError(SocialnavError):
    """A ``summary.json`` that socialnav did not write (one line for the user)."""


def _version() -> str:
    try:
        return importlib.metadata.version("socialnav")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _files(parts: Sequence[Path]) -> list[dict[str, Any]]:
    """Each input file (a ``.bag`` itself, a ROS 2 bag folder's files, sorted) by its name in
    the recording, its size and modification time: a recording moved elsewhere is the same."""
    out = []
    for part in parts:
        part = Path(part)
        files = sorted(f for f in part.rglob("*") if f.is_file()) if part.is_dir() else [part]
        for f in files:
            st = f.stat()
            name = f.relative_to(part.parent).as_posix()
            out.append({"file": name, "size": st.st_size, "mtime_ns": st.st_mtime_ns})
    return out


@lru_cache(maxsize=8)
def _sha(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _sha_of(path: Path) -> str:
    st = path.stat()  # cached by size and time: a replayed folder hashes each file once
    return _sha(str(path.resolve()), st.st_size, st.st_mtime_ns)


def _config_digest(cfg: Config) -> str:
    fields = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in _NOT_OUTPUTS}
    text = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _weights(cfg: Config) -> dict[str, str]:
    from costmap.model import DEFAULT_WEIGHTS
    from perception.weights import default_weights

    out = {
        "detector": _sha_of(default_weights())[:16],
        "model": _sha_of(Path(cfg.model) if cfg.model else DEFAULT_WEIGHTS)[:16],
    }
    if cfg.calib not in (None, "auto"):
        out["calibration"] = _sha_of(Path(cfg.calib))[:16]
    return out


def provenance(cfg: Config, parts: Sequence[Path]) -> dict[str, Any]:
    """The block a replay of ``parts`` with ``cfg`` writes into its summary."""
    return {
        "socialnav": _version(),
        "recording": _files(parts),
        "config": _config_digest(cfg),
        "weights": _weights(cfg),
    }


def read_summary(path: Path) -> dict[str, Any]:
    """A ``summary.json`` written by socialnav.

    Raises:
        ForeignSummaryError: it is not JSON, not an object, or has no frame counts.
    """
    try:
        summary = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        msg = f"{path} is not a socialnav summary ({err}); pass --force to replace it"
        raise ForeignSummaryError(msg) from err
    frames = summary.get("frames") if isinstance(summary, dict) else None
    if not isinstance(frames, dict) or "processed" not in frames:
        msg = f"{path} is not a socialnav summary (no frame counts); pass --force to replace it"
        raise ForeignSummaryError(msg)
    return summary


def change(summary: dict[str, Any], expected: dict[str, Any]) -> str | None:
    """What differs between the summary's provenance and ``expected`` (None: nothing)."""
    had = summary.get("provenance")
    if not isinstance(had, dict):
        return "written without a provenance (an older socialnav)"
    if had.get("recording") != expected["recording"]:
        return "the recording changed"
    weights, now = had.get("weights") or {}, expected["weights"]
    for key, what in (("model", "model"), ("detector", "detector's weights")):
        if weights.get(key) != now[key]:
            return f"the {what} changed"
    if weights.get("calibration") != now.get("calibration"):
        return "the calibration changed"
    if had.get("config") != expected["config"]:
        return "the configuration changed"
    if had.get("socialnav") != expected["socialnav"]:
        return f"socialnav changed ({had.get('socialnav')} → {expected['socialnav']})"
    return None
