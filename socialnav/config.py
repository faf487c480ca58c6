"""The pipeline's one configuration record, validated once, whatever fills it.

The same names serve everywhere: command-line flags (``--pair-tolerance-ms``), the params file
(``pair_tolerance_ms:``) and ROS parameters (``-p pair_tolerance_ms:=30``; ``topics.rgb`` for
the topic overrides). ``Config.from_mapping`` checks a mapping of them and says what is wrong
in one line (``where: key: why``).

Params file keys (all optional)::

    profile: auto                    # topic defaults: auto (replay: detected; live: TIAGo's
                                     # profile of the node's ROS version), tiago-ros1, tiago-ros2
    topics: {rgb: /xtion/rgb/image_raw, depth: ..., camera_info: ..., scan: ..., goal: ...}
    world_frame: odom
    robot_frame: base_footprint
    goal: [4.0, 1.5]                 # fixed goal in the world frame (default: the goal topic)
    calib: head.yaml                 # camera pose from a calibration file (or auto) instead of TF
    every: 1                         # run the network every N-th frame
    detector: auto                   # auto, pytorch, openvino, onnx
    device: cpu                      # where the detector runs: cpu, cuda, cuda:N, auto (cuda
                                     # when torch sees a GPU; auto's detector is then pytorch)
    imgsz: 640
    fast_imgsz: 320
    full_every: 4
    full_band: true                  # the full size on the rows where people beyond the fast
                                     # size's reach can stand only (perception.band; needs
                                     # the floor at z = 0 of the world frame)
    conf: 0.25
    model: weights.safetensors       # default: the shipped model
    pair_tolerance_ms: 16.7          # largest colour-depth stamp difference
    scan_tolerance_ms: 100           # largest image-scan stamp difference
    max_wait_ms: 500                 # live: longest wait for depth, scan and TF of an image
    precision: auto                  # the detector's: auto (INT8 where the CPU runs it and the
                                     # INT8 model passed its gate), fp32, int8
    threads: 1                       # the detector's threads (default: half the CPUs, at least
                                     # 1; socialnav.runtime)
    costmap_topic: /social_costmap
    people_topic: /social_costmap/people
    rerun: live.rrd                  # a rerun recording (replay: or a folder), or a viewer's
                                     # address: rerun+http://HOST:9876/proxy
    rerun_depth: reduced             # reduced (1/4 resolution, every 2nd frame) or full
    laser_people: false              # people from the base laser too, where the camera sees
                                     # no one (perception.laser; off: chair legs look like legs)

A colour or depth topic ending in ``/compressed`` or ``/compressedDepth`` is read as
sensor_msgs/CompressedImage.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from bags.frames import ROLES, SyncConfig
from bags.reader import PROFILES, TopicMap
from perception.backends import PRECISIONS
from perception.detector import DEVICES, is_device
from perception.laser import LaserPeopleConfig
from perception.localize import LocalizeConfig
from socialnav.errors import SocialnavError
from tracking.tracker import TrackerConfig

__all__ = ["FULL_EVERY", "KEYS", "Config", "ConfigError", "read_config"]

#: The detector runs at the full image size every this many frames, at the fast size between
#: (scripts/bench_tracking.py: 0 id switches, 0 frames lost, as at full size on every frame; with
#: 6 the farthest queued person is never confirmed; speed: README, "Speed on a robot's CPU").
FULL_EVERY = 4

_DETECTORS = ("auto", "pytorch", "openvino", "onnx")


class ConfigError(SocialnavError, ValueError):
    """A bad option (one line: where, which key, what is wrong)."""


@dataclass(frozen=True)
class Config:
    """Everything the pipeline, the replay and the live nodes are told (see the module
    docstring for the meaning of each field; ``localize``, ``tracker`` and ``laser`` are set in
    code)."""

    profile: str = "auto"
    topics: dict[str, str] = field(default_factory=dict)
    world_frame: str = "odom"
    robot_frame: str = "base_footprint"
    goal: tuple[float, float] | None = None
    calib: str | None = None
    every: int = 1
    detector: str = "auto"
    device: str = "cpu"
    precision: str = "auto"
    imgsz: int = 640
    fast_imgsz: int = 320
    full_every: int = FULL_EVERY
    full_band: bool = True
    conf: float = 0.25
    model: str | None = None
    pair_tolerance_ms: float = 16.666667
    scan_tolerance_ms: float = 100.0
    max_wait_ms: float = 500.0
    threads: int | None = None
    costmap_topic: str = "/social_costmap"
    people_topic: str = "/social_costmap/people"
    rerun: str | None = None
    rerun_depth: str = "reduced"
    localize: LocalizeConfig = LocalizeConfig()
    tracker: TrackerConfig = TrackerConfig()
    laser_people: bool = False
    laser: LaserPeopleConfig = LaserPeopleConfig()

    @property
    def sync(self) -> SyncConfig:
        """Stream matching."""
        return SyncConfig(
            pair_tolerance_ns=round(self.pair_tolerance_ms * 1e6),
            scan_tolerance_ns=round(self.scan_tolerance_ms * 1e6),
        )

    def topic_map(self, ros1: bool) -> TopicMap:
        """Live topics: the profile's (``auto``: TIAGo's of that ROS) with the overrides."""
        profile = (
            self.profile if self.profile != "auto" else ("tiago-ros1" if ros1 else "tiago-ros2")
        )
        return replace(PROFILES[profile], **self.topics)

    @property
    def rerun_viewer(self) -> bool:
        """Whether ``rerun`` names a viewer to stream to rather than a file."""
        return self.rerun is not None and "://" in self.rerun

    @classmethod
    def from_mapping(
        cls,
        doc: Mapping[str, Any],
        where: str,
        *,
        name: Callable[[str], str] = str,
        base: Config | None = None,
    ) -> Config:
        """Check ``doc`` (keys as in the params file) and apply it over ``base`` (defaults).

        Args:
            doc: option name → value.
            where: what the options came from, for messages (a file, ``command line``).
            name: how a key is spelled there, for messages (``--full-every``).
            base: the configuration the options change.

        Raises:
            ConfigError: an unknown key or a bad value; the message names it.
        """
        known = KEYS
        unknown = sorted(set(doc) - set(known))
        if unknown:
            msg = f"{where}: unknown parameter {unknown[0]!r}; known: {', '.join(known)}"
            raise ConfigError(msg)
        values = {
            k: _CHECKS[k](v, _prefixed(ConfigError, f"{where}: {name(k)}")) for k, v in doc.items()
        }
        return replace(base or cls(), **values)


def _prefixed(bad: Callable[[str], ConfigError], prefix: str) -> Callable[[str], ConfigError]:
    """``bad`` with ``prefix: `` before each message."""
    return lambda why: bad(f"{prefix}: {why}")


def _string(v: Any, bad: Callable[[str], ConfigError]) -> str:
    if not isinstance(v, str) or not v:
        raise bad(f"a non-empty string, not {v!r}")
    return v


def _choice(options: tuple[str, ...]) -> Callable[[Any, Callable[[str], ConfigError]], str]:
    def check(v: Any, bad: Callable[[str], ConfigError]) -> str:
        if v not in options:
            raise bad(f"one of {', '.join(options)}, not {v!r}")
        return v

    return check


def _topic(v: Any, bad: Callable[[str], ConfigError]) -> str:
    if not isinstance(v, str) or not v.startswith("/"):
        raise bad(f"a topic name starting with '/', not {v!r}")
    return v


def _file(must_exist: bool) -> Callable[..., str | None]:
    def check(v: Any, bad: Callable[[str], ConfigError]) -> str | None:
        if v is None or v == "":  # ROS parameters have no None: an empty string means unset
            return None
        if not isinstance(v, str):
            raise bad(f"a file name, not {v!r}")
        if must_exist and v != "auto" and not Path(v).is_file():
            raise bad(f"file not found: {v}")
        return v

    return check


def _device(v: Any, bad: Callable[[str], ConfigError]) -> str:
    if not is_device(v):
        raise bad(f"one of {DEVICES}, not {v!r}")
    return str(v)


def _size(v: Any, bad: Callable[[str], ConfigError]) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0 or v % 32:
        raise bad(f"a positive multiple of 32, not {v!r}")
    return v


def _flag(v: Any, bad: Callable[[str], ConfigError]) -> bool:
    if not isinstance(v, bool):
        raise bad(f"true or false, not {v!r}")
    return v


def _count(v: Any, bad: Callable[[str], ConfigError]) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise bad(f"an integer ≥ 1, not {v!r}")
    return v


def _threads(v: Any, bad: Callable[[str], ConfigError]) -> int | None:
    return None if v is None else _count(v, bad)


def _conf(v: Any, bad: Callable[[str], ConfigError]) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v < 1.0:
        raise bad(f"between 0 and 1, not {v!r}")
    return float(v)


def _ms(v: Any, bad: Callable[[str], ConfigError]) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v < 1e6:
        raise bad(f"a number of milliseconds ≥ 0 (below 1e6), not {v!r}")
    return float(v)


def _goal(v: Any, bad: Callable[[str], ConfigError]) -> tuple[float, float] | None:
    if v is None or (isinstance(v, list | tuple) and len(v) == 0):
        return None
    if (
        not isinstance(v, list | tuple)
        or len(v) != 2
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        or not all(math.isfinite(x) for x in v)
    ):
        raise bad(f"[x, y] in metres, not {v!r}")
    return (float(v[0]), float(v[1]))


def _topics(v: Any, bad: Callable[[str], ConfigError]) -> dict[str, str]:
    if not isinstance(v, Mapping):
        raise bad(f"a mapping role → topic, not {v!r}")
    for role, topic in v.items():
        if role not in ROLES:
            raise bad(f"unknown role {role!r}; roles: {', '.join(sorted(ROLES))}")
        _topic(topic, _prefixed(bad, str(role)))
    return dict(v)


_CHECKS: dict[str, Callable[[Any, Callable[[str], ConfigError]], Any]] = {
    "profile": _choice(("auto", *PROFILES)),
    "topics": _topics,
    "world_frame": _string,
    "robot_frame": _string,
    "goal": _goal,
    "calib": _file(True),
    "every": _count,
    "detector": _choice(_DETECTORS),
    "device": _device,
    "precision": _choice(PRECISIONS),
    "imgsz": _size,
    "fast_imgsz": _size,
    "full_every": _count,
    "full_band": _flag,
    "conf": _conf,
    "model": _file(True),
    "pair_tolerance_ms": _ms,
    "scan_tolerance_ms": _ms,
    "max_wait_ms": _ms,
    "threads": _threads,
    "costmap_topic": _topic,
    "people_topic": _topic,
    "rerun": _file(False),
    "rerun_depth": _choice(("reduced", "full")),
    "laser_people": _flag,
}

#: The option names (params file keys, ROS parameters; flags with ``-`` for ``_``).
KEYS = tuple(_CHECKS)


def read_config(path: str | Path | None, base: Config | None = None) -> Config:
    """The options of a params YAML file over ``base`` (None: ``base`` or the defaults).

    A ROS 2 params file (``node_name: {ros__parameters: {...}}``) is read as well: the
    parameters of its first node.

    Raises:
        ConfigError: unreadable file, unknown key or a bad value (the message names it).
    """
    if path is None:
        return base or Config()
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except OSError as err:
        msg = f"cannot read {path}: {err.strerror or err}"
        raise ConfigError(msg) from err
    except UnicodeDecodeError as err:
        msg = f"{path}: not a text file ({err.reason} at byte {err.start})"
        raise ConfigError(msg) from err
    except yaml.YAMLError as err:
        msg = f"{path}: not YAML: {str(err).splitlines()[0]}"
        raise ConfigError(msg) from err
    if not isinstance(doc, dict):
        msg = f"{path}: expected a mapping of parameters, got {type(doc).__name__}"
        raise ConfigError(msg)
    nodes = [v for v in doc.values() if isinstance(v, dict) and "ros__parameters" in v]
    if nodes and len(nodes) == len(doc):
        doc = nodes[0]["ros__parameters"] or {}
    return Config.from_mapping(doc, str(path), base=base)
