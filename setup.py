"""The ROS 2 (ament_python) side of the package; the rest is in pyproject.toml.

``colcon build`` in a ROS 2 workspace reads package.xml and runs this file: besides the Python
packages it installs the files ROS 2 looks up by package name, so that ``ros2 run socialnav live``
and ``ros2 launch socialnav socialnav.launch.py`` work. pip installs the same files under its
prefix (harmless there).
"""

from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).parent


def files(folder: str, pattern: str) -> list[str]:
    return sorted(str(p.relative_to(ROOT)) for p in (ROOT / folder).glob(pattern))


setup(
    python_requires=">=3.10",
    data_files=[
        ("share/ament_index/resource_index/packages", ["ament/resource/socialnav"]),
        ("share/socialnav", ["package.xml"]),
        ("share/socialnav/launch", files("launch", "*.launch.py")),
        ("share/socialnav/config", files("config", "*")),
        ("lib/socialnav", ["ament/live"]),  # what ros2 run finds
    ],
)
