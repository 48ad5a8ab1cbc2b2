<?xml version="1.0"?>
<!-- A minimal ROS 1 package so roslaunch can find the artmap node: put this folder on
     ROS_PACKAGE_PATH (see docs/ros.md). artmap itself is a pip package. -->
<package format="2">
  <name>artmap_ros</name>
  <version>0.1.0</version>
  <description>Launch files for the artmap artifacts-mapping node</description>
  <maintainer email="artmap@example.invalid">artmap developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rospy</exec_depend>
  <exec_depend>message_filters</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
</package>
