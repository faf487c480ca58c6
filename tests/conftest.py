"""Shared fixtures."""

from __future__ import annotations

import pytest
import torch

#: Tests left out of the fast lane (``make check``; ``make test`` runs them all): those that start
#: middleware (a ROS master, DDS, Ray), render recordings of the sample world, export or quantize
#: a detector, or train.
HEAVY_FIXTURES = frozenset(
    {"sample_bag", "sprites", "collection", "export_cache", "ros_master", "head", "ros2_env"}
)
HEAVY_MODULES = frozenset(
    {
        "test_ament",
        "test_cluster",
        "test_live",
        "test_ros2",
        "test_ros2_env",
        "test_launch",
        "test_reproducible",
        "test_train",
        "test_quantize",
        "test_real_hsr",
        "test_shipped_model",
        "test_episode",
        "test_simulate",
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the heavy tests ``heavy`` (``pytest -m "not heavy"`` is the fast lane)."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        fixtures = set(getattr(item, "fixturenames", ()))
        if module in HEAVY_MODULES or fixtures & HEAVY_FIXTURES:
            item.add_marker(pytest.mark.heavy)


def pytest_configure(config: pytest.Config) -> None:
    """The offline settings, as the ``socialnav`` command sets them: before any test imports
    ultralytics or OpenVINO, which read them then."""
    from perception.detector import stay_offline

    stay_offline()


@pytest.fixture(autouse=True, scope="session")
def _torch_threads() -> None:
    torch.set_num_threads(2)


@pytest.fixture(scope="session")
def sprites():
    """Persons cut out of ultralytics' bus.jpg by the real YOLOv8n."""
    from sampleworld.sprites import person_sprites

    return person_sprites()


@pytest.fixture(scope="session")
def sample_bag(tmp_path_factory, sprites):
    """The full sample recording (ROS 2), written once per test session."""
    from sampleworld.world import write_sample

    return write_sample(tmp_path_factory.mktemp("sample") / "tiago_sample", sprites, progress=False)


@pytest.fixture(scope="session")
def export_cache(tmp_path_factory):
    """A fresh cache for exported detectors (so the export itself is tested)."""
    import os

    path = tmp_path_factory.mktemp("cache")
    old = os.environ.get("SOCIALNAV_CACHE")
    os.environ["SOCIALNAV_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("SOCIALNAV_CACHE", None)
    else:
        os.environ["SOCIALNAV_CACHE"] = old
