<?xml version="1.0"?>
<!--
  socialnav's live node (ROS 1): the social cost map as nav_msgs/OccupancyGrid on /social_costmap
  (latched), for move_base's local costmap (config/move_base_social_costmap.yaml).

    roslaunch launch/socialnav.launch                                  # TIAGo defaults
    roslaunch launch/socialnav.launch params:=/path/to/params.yaml socialnav:=/path/to/.venv/bin/socialnav

  socialnav is a pip package, not a catkin package, and roslaunch's <node> only starts an
  executable found inside a ROS package (pkg/type). So the node borrows a type that exists wherever
  roslaunch does (rosout, which roslaunch itself starts with every master) and replaces it with
  launch-prefix: roslaunch runs

    /bin/sh -c SCRIPT SOCIALNAV PARAMS /path/to/rosout/rosout [remaps] __name:=NAME __log:=LOGFILE

  and SCRIPT drops PARAMS and the placeholder and execs SOCIALNAV (in the same process, so that
  roslaunch's SIGINT on shutdown reaches the node itself) with: live, the ros1 flag, the params
  flag with PARAMS, then [remaps] __name:=NAME __log:=LOGFILE; rospy reads __name, __log and any
  <remap> from the command line, as for any ROS node.
-->
<launch>
  <arg name="params" default="$(dirname)/../config/tiago_ros1.yaml"
       doc="the node's parameters file (keys: the README, socialnav live)"/>
  <arg name="socialnav" default="socialnav"
       doc="the socialnav executable: a name on PATH or a path, e.g. a virtualenv's bin/socialnav"/>
  <arg name="node_name" default="socialnav" doc="the ROS node name"/>
  <arg name="output" default="screen" doc="screen or log"/>
  <arg name="respawn" default="false" doc="restart the node when it exits"/>

  <node name="$(arg node_name)" pkg="rosout" type="rosout" output="$(arg output)"
        respawn="$(arg respawn)"
        launch-prefix="/bin/sh -c 'p=$1; shift 2; exec &quot;$0&quot; live --ros1 --params &quot;$p&quot; &quot;$@&quot;' &quot;$(arg socialnav)&quot; &quot;$(arg params)&quot;"/>
</launch>
