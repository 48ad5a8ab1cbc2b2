"""The ROS 1 ``artmap`` node (rospy): ``python -m artmap.ros.ros1_node _param:=value ...``.

Subscribes (message_filters approximate time sync) to the segmentation image
(``~image_topic``, or ``~ids_topic`` with the ``instance-ids`` segmenter), the
aligned depth (``~depth_topic``) and the lidar (``~lidar_topic``), plus
``~camera_info_topic``, ``/tf`` and ``/tf_static``. Publishes
``~markers`` (visualization_msgs/MarkerArray: stable and temporary artifacts)
at ``~markers_rate_hz``. ``~set_classes`` (std_msgs/String, comma-separated,
empty = all) and the ``~reload_classes`` service (std_srvs/Trigger, reads the
``~classes`` parameter) change the class filter at run time; ``~save``
(std_srvs/Trigger) writes the map now. Checkpoints every
``~checkpoint_every_s`` or ``~checkpoint_every_frames``; the map is saved to ``~output`` on shutdown
(SIGINT/SIGTERM). Parameters: docs/ros.md. With ``~interactive_markers`` (default
true) the stable artifacts are also served as Rviz interactive markers on
``~artifacts`` with a right-click menu Go To / Delete / Relabel (docs/ui.md).
"""

from __future__ import annotations

import contextlib
import sys
from typing import Any

from artmap.errors import ArtmapError
from artmap.ros._env import import_rospy
from artmap.ros.live import NodeParams
from artmap.ros.live_edit import EditableLiveMapper


def read_params(rospy: Any) -> NodeParams:
    """The private parameters that are set, over ``~config`` (docs/ros.md)."""
    values = {n: rospy.get_param("~" + n) for n in NodeParams.names() if rospy.has_param("~" + n)}
    return NodeParams.from_mapping(values)


def _interactive_markers(rospy: Any, live: EditableLiveMapper) -> Any:
    """Rviz right-click menus (Go To / Delete / Relabel) on ``~artifacts``; see docs/ui.md.

    Parameters: ``~interactive_markers`` (default true), ``~goal_topic``
    (``/move_base_simple/goal``), ``~goal_standoff`` [m] (0.5), ``~goals_log`` (JSONL path,
    default: beside ``~output``).
    """
    if not rospy.get_param("~interactive_markers", True):
        return None
    from pathlib import Path

    from artmap.editing import GoalLog
    from artmap.ros.ros1_goal import DEFAULT_GOAL_TOPIC, Ros1GoalSink
    from artmap.ros.ros1_interactive import ArtifactMarkerServer

    out = Path(live.output)
    goals_log = rospy.get_param("~goals_log", str(out.with_name(out.stem + ".goals.jsonl")))
    live.editor.sinks = [Ros1GoalSink(rospy.get_param("~goal_topic", DEFAULT_GOAL_TOPIC)),
                         GoalLog(goals_log)]  # fmt: skip
    live.editor.standoff = float(rospy.get_param("~goal_standoff", 0.5))
    return ArtifactMarkerServer(live.editor, topic_ns=rospy.get_name() + "/artifacts",
                                refresh_hz=max(live.params.markers_rate_hz, 0.01))  # fmt: skip


def _pose_covariance_type(params: NodeParams) -> Any:
    """The message class of ``~pose_covariance_topic`` (``~pose_covariance_type``, validated by
    the config's ``live`` section): PoseWithCovarianceStamped or Odometry."""
    if params.pose_covariance_type == "Odometry":
        from nav_msgs.msg import Odometry

        return Odometry
    from geometry_msgs.msg import PoseWithCovarianceStamped

    return PoseWithCovarianceStamped


def _subscribe_map(rospy: Any, topic: str, live: EditableLiveMapper) -> None:
    """The occupancy grid of ``lidar.static_map``; without nav_msgs the node maps without it."""
    try:
        from nav_msgs.msg import OccupancyGrid
    except ImportError:
        rospy.logwarn("~map_topic %s not subscribed: nav_msgs is not installed (Debian: "
                      "apt-get install python3-nav-msgs); the lidar's static map is off", topic)  # fmt: skip
        return
    rospy.Subscriber(topic, OccupancyGrid, live.set_occupancy_grid, queue_size=1)


def _subscribe(rospy: Any, params: NodeParams, live: EditableLiveMapper) -> str:
    """TF, camera info, labels, pose covariance and the synchronised frame topics; the anchor."""
    import message_filters
    from sensor_msgs.msg import CameraInfo, Image, PointCloud2
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    rospy.Subscriber("/tf", TFMessage, lambda m: live.add_tf(m), queue_size=100)
    rospy.Subscriber("/tf_static", TFMessage, lambda m: live.add_tf(m, static=True), queue_size=100)
    rospy.Subscriber(params.camera_info_topic, CameraInfo, live.set_camera_info, queue_size=1)
    if params.labels_topic:
        rospy.Subscriber(params.labels_topic, String, lambda m: live.set_labels(m.data))
    if params.map_topic:
        _subscribe_map(rospy, params.map_topic, live)
    if params.pose_covariance_topic:
        rospy.Subscriber(params.pose_covariance_topic, _pose_covariance_type(params),
                         live.add_pose_covariance, queue_size=50)  # fmt: skip

    anchor = params.ids_topic if live.wants_ids else params.image_topic
    subs = [message_filters.Subscriber(anchor, Image)]
    roles = ["anchor"]
    if params.depth_topic:
        subs.append(message_filters.Subscriber(params.depth_topic, Image))
        roles.append("depth")
    if params.lidar_topic:
        subs.append(message_filters.Subscriber(params.lidar_topic, PointCloud2))
        roles.append("lidar")

    def on_sync(*msgs: Any) -> None:
        got = dict(zip(roles, msgs, strict=True))
        live.submit(got["anchor"], got.get("depth"), got.get("lidar"))

    if len(subs) == 1:
        subs[0].registerCallback(on_sync)
    else:
        sync = message_filters.ApproximateTimeSynchronizer(
            subs, queue_size=params.queue_size, slop=params.sync_slop_s
        )
        sync.registerCallback(on_sync)
    return anchor


def _markers_publisher(rospy: Any, params: NodeParams, live: EditableLiveMapper) -> Any:
    """``~markers`` (latched), published every 1 / ``~markers_rate_hz``; the publish function."""
    from visualization_msgs.msg import MarkerArray

    from artmap.ros.ros1 import marker_array

    pub = rospy.Publisher("~markers", MarkerArray, queue_size=1, latch=True)

    def publish(_event: Any = None) -> None:
        pub.publish(marker_array(live.markers(), params.map_frame, rospy.Time.now().to_nsec()))

    rospy.Timer(rospy.Duration(1.0 / max(params.markers_rate_hz, 0.01)), publish)
    return publish


def _class_and_save_services(rospy: Any, live: EditableLiveMapper) -> None:
    """``~set_classes`` (topic), ``~reload_classes`` and ``~save`` (std_srvs/Trigger)."""
    from std_msgs.msg import String
    from std_srvs.srv import Trigger, TriggerResponse

    def on_classes(msg: Any) -> None:
        names = [c.strip() for c in msg.data.split(",") if c.strip()]
        live.set_classes(names or None)
        rospy.loginfo("artmap: classes set to %s", names or "all")

    rospy.Subscriber("~set_classes", String, on_classes)

    def reload_classes(_req: Any) -> Any:
        value = rospy.get_param("~classes", None)
        if isinstance(value, str):
            value = [c.strip() for c in value.split(",") if c.strip()]
        live.set_classes(value or None)
        return TriggerResponse(success=True, message=f"classes: {value or 'all'}")

    def save(_req: Any) -> Any:
        try:
            return TriggerResponse(success=True, message=str(live.save()))
        except (OSError, ArtmapError) as exc:  # e.g. a full disk: the service says so
            return TriggerResponse(success=False, message=f"cannot save: {exc}")

    rospy.Service("~reload_classes", Trigger, reload_classes)
    rospy.Service("~save", Trigger, save)


def _on_shutdown(rospy: Any, live: EditableLiveMapper, publish: Any) -> None:
    """On SIGINT/SIGTERM: finalize and save the map, publish the final markers, log the counts."""

    def on_shutdown() -> None:
        try:
            path = live.shutdown()
        except ArtmapError as exc:  # one line naming the last good checkpoint
            rospy.logerr("artmap: %s", exc)
            return
        with contextlib.suppress(Exception):  # the final map, if the publisher still works
            publish()
        rospy.loginfo(
            "artmap: %d frames mapped, %d dropped, skipped %s; map saved to %s",
            live.processed, live.frames_dropped, live.skipped, path,
        )  # fmt: skip

    rospy.on_shutdown(on_shutdown)


def main(argv: list[str] | None = None) -> int:
    rospy = import_rospy()
    rospy.init_node("artmap", argv=argv)
    params = read_params(rospy)
    live = EditableLiveMapper(params)  # a LiveMapper whose map Rviz can edit (~interactive_markers)
    anchor = _subscribe(rospy, params, live)
    publish = _markers_publisher(rospy, params, live)
    _class_and_save_services(rospy, live)
    _interactive_markers(rospy, live)  # refreshes itself at ~markers_rate_hz
    _on_shutdown(rospy, live, publish)
    rospy.loginfo("artmap: mapping %s into %s", anchor, params.output)
    rospy.spin()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv))
