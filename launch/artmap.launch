<?xml version="1.0"?>
<!-- artmap live node (ROS 1). Parameters: docs/ros.md.
     export ROS_PACKAGE_PATH=$PWD/launch:$ROS_PACKAGE_PATH
     roslaunch artmap_ros artmap.launch model:=/path/yolov8n-seg.onnx output:=/tmp/artifacts.yaml
     The node runs with the `python3` on PATH, which must have artmap installed. -->
<launch>
  <arg name="segmenter" default="onnx"/>
  <arg name="model" default=""/>
  <arg name="names" default=""/>
  <arg name="classes" default="" doc="comma-separated; empty = all"/>
  <arg name="image_topic" default="/camera/color/image_raw"/>
  <arg name="depth_topic" default="/camera/aligned_depth_to_color/image_raw"/>
  <arg name="camera_info_topic" default="/camera/color/camera_info"/>
  <arg name="lidar_topic" default="" doc="sensor_msgs/PointCloud2; empty = camera only"/>
  <arg name="map_frame" default="map"/>
  <arg name="base_frame" default="base_link"/>
  <arg name="config" default="" doc="artmap config YAML"/>
  <arg name="output" default="$(env HOME)/artifacts.yaml"/>
  <arg name="checkpoint_every_s" default="10.0"/>
  <arg name="checkpoint_every_frames" default="100"/>

  <node name="artmap" pkg="artmap_ros" type="artmap_node" output="screen" required="true">
    <param name="segmenter" value="$(arg segmenter)"/>
    <param name="model" value="$(arg model)"/>
    <param name="names" value="$(arg names)"/>
    <param name="classes" value="$(arg classes)"/>
    <param name="image_topic" value="$(arg image_topic)"/>
    <param name="depth_topic" value="$(arg depth_topic)"/>
    <param name="camera_info_topic" value="$(arg camera_info_topic)"/>
    <param name="lidar_topic" value="$(arg lidar_topic)"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="config" value="$(arg config)"/>
    <param name="output" value="$(arg output)"/>
    <param name="checkpoint_every_s" value="$(arg checkpoint_every_s)"/>
    <param name="checkpoint_every_frames" value="$(arg checkpoint_every_frames)"/>
  </node>
</launch>
