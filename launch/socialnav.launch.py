"""socialnav's live node (ROS 2): the social cost map on /social_costmap for Nav2.

    ros2 launch socialnav socialnav.launch.py                    # colcon-built: TIAGo defaults
    ros2 launch launch/socialnav.launch.py params:=/path/to/params.yaml \
        socialnav:=/path/to/.venv/bin/socialnav use_sim_time:=true lifecycle:=managed

runs, as one process,

    SOCIALNAV live --ros2 --lifecycle LIFECYCLE --params PARAMS \
        --ros-args -r __node:=NODE_NAME -p use_sim_time:=USE_SIM_TIME

a lifecycle (managed) node: ``lifecycle:=autostart`` (the default) configures and activates
itself, as a lifecycle manager with autostart does, for robots without Nav2's;
``lifecycle:=managed`` waits for configure and activate (add NODE_NAME to the
``node_names`` of a ``nav2_lifecycle_manager``); ``lifecycle:=off`` is a plain node. An
ExecuteProcess, not launch_ros' Node: socialnav also runs from a pip virtual environment, where
there is no package to look an executable up in; ``socialnav`` is the executable's name on PATH
(a colcon install space puts it there) or its path (a virtual environment's ``bin/socialnav``).
This file uses only the ``launch`` package, which ``ros2 launch`` always has, and finds the
configs beside it (``config/`` in the repository, ``share/socialnav/config`` installed). The
node publishes /social_costmap transient-local (latched), as Nav2's StaticLayer expects with
``map_subscribe_transient_local: true`` (see config/nav2_social_costmap.yaml). Under Fast DDS
the node runs with the profile config/fastdds_live.xml (its reliable writers announce every
100 ms, not every 3 s: a lost sample is repaired within about 100 ms; README, "Live on the
robot") unless FASTDDS_DEFAULT_PROFILES_FILE is set or ``fastdds_profile:=`` names another;
other RMWs ignore it. The camera driver wants the same profile, set where it is launched. On
shutdown (Ctrl-C) launch sends the node SIGINT; it prints its summary and exits.
"""

from pathlib import Path

# launch.actions and launch.substitutions are attributes of the package (one import: with this
# repository's launch/ folder, ruff would sort "from launch..." imports as first-party)
import launch

CONFIG = Path(__file__).resolve().parent.parent / "config"
DEFAULT_PARAMS = CONFIG / "tiago_ros2.yaml"
DEFAULT_FASTDDS_PROFILE = CONFIG / "fastdds_live.xml"


def generate_launch_description() -> launch.LaunchDescription:
    """The launch arguments and the node."""
    params = launch.substitutions.LaunchConfiguration("params")
    socialnav = launch.substitutions.LaunchConfiguration("socialnav")
    node_name = launch.substitutions.LaunchConfiguration("node_name")
    use_sim_time = launch.substitutions.LaunchConfiguration("use_sim_time")
    fastdds_profile = launch.substitutions.LaunchConfiguration("fastdds_profile")
    lifecycle = launch.substitutions.LaunchConfiguration("lifecycle")
    return launch.LaunchDescription(
        [
            launch.actions.DeclareLaunchArgument(
                "params",
                default_value=str(DEFAULT_PARAMS),
                description="the node's parameters file (keys: the README, socialnav live)",
            ),
            launch.actions.DeclareLaunchArgument(
                "socialnav",
                default_value="socialnav",
                description="the socialnav executable: a name on PATH or a path, e.g. a "
                "virtual environment's bin/socialnav",
            ),
            launch.actions.DeclareLaunchArgument(
                "node_name", default_value="socialnav", description="the ROS node name"
            ),
            launch.actions.DeclareLaunchArgument(
                "use_sim_time",
                default_value="false",
                choices=["true", "false"],
                description="use /clock (simulation, a bag played with --clock)",
            ),
            launch.actions.DeclareLaunchArgument(
                "lifecycle",
                default_value="autostart",
                choices=["autostart", "managed", "off"],
                description="autostart: a lifecycle node that configures and activates itself; "
                "managed: one that waits for a lifecycle manager; off: a plain node",
            ),
            launch.actions.DeclareLaunchArgument(
                "fastdds_profile",
                default_value=launch.substitutions.EnvironmentVariable(
                    "FASTDDS_DEFAULT_PROFILES_FILE", default_value=str(DEFAULT_FASTDDS_PROFILE)
                ),
                description="the node's Fast DDS XML profile (default: "
                "$FASTDDS_DEFAULT_PROFILES_FILE, else config/fastdds_live.xml)",
            ),
            launch.actions.ExecuteProcess(
                name=node_name,
                cmd=[
                    socialnav,
                    "live",
                    "--ros2",
                    "--lifecycle",
                    lifecycle,
                    "--params",
                    params,
                    "--ros-args",
                    "-r",
                    ["__node:=", node_name],
                    "-p",
                    ["use_sim_time:=", use_sim_time],
                ],
                additional_env={"FASTDDS_DEFAULT_PROFILES_FILE": fastdds_profile},
                output="screen",
                # SIGINT first (the node stops cleanly on it), SIGTERM after this many seconds
                sigterm_timeout="10",
            ),
        ]
    )
