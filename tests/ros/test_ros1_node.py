"""Integration: the ROS 1 node against a real roscore (skipped when ROS 1 is not installed).

Starts ``roscore`` on a free port, the node as a subprocess, publishes a short
simulated sequence, and checks the MarkerArray and the YAML saved on SIGTERM.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from artmap.io.map_yaml import load_map
from tests._ros import import_rospy, skip_without_ros, wait_for

from ._frames import T0, S, frame_values, render

rospy = import_rospy()
pytestmark = skip_without_ros(rospy)
#: the publisher's frame period [s]: a camera's rate, not a wait for a result
FRAME_PERIOD_S = 0.25


def _messages(values: dict[str, Any]) -> dict[str, Any]:
    from geometry_msgs.msg import TransformStamped
    from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    from artmap.ros.ros1 import fill

    def tf(v: dict) -> Any:
        return TFMessage(transforms=[fill(TransformStamped(), t) for t in v["transforms"]])

    lidar = dict(values["lidar"])
    fields = [fill(PointField(), f) for f in lidar.pop("fields")]
    pc = fill(PointCloud2(), lidar)
    pc.fields = fields
    return {
        "tf_static": tf(values["tf_static"]),
        "tf": tf(values["tf"]),
        "camera_info": fill(CameraInfo(), values["camera_info"]),
        "depth": fill(Image(), values["depth"]),
        "ids": fill(Image(), values["ids"]),
        "lidar": pc,
        "labels": fill(String(), values["labels"]),
    }


def test_node_publishes_markers_and_saves_on_sigterm(ros_master: dict, tmp_path: Path) -> None:
    from sensor_msgs.msg import CameraInfo, Image, PointCloud2
    from std_msgs.msg import String
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    out = tmp_path / "artifacts.yaml"
    node_env = dict(ros_master, PYTHONUNBUFFERED="1")
    log = (tmp_path / "node.log").open("w")
    node = subprocess.Popen(
        [sys.executable, "-m", "artmap.ros.ros1_node", "__name:=artmap",
         "_segmenter:=instance-ids", "_ids_topic:=/camera/instance_ids",
         "_labels_topic:=/camera/instance_classes", "_lidar_topic:=/lidar/points",
         f"_output:={out}", "_markers_rate_hz:=5.0", "_checkpoint_every_s:=1.0"],
        env=node_env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        latched = dict(queue_size=10, latch=True)
        pubs = {
            "tf_static": rospy.Publisher("/tf_static", TFMessage, **latched),
            "labels": rospy.Publisher("/camera/instance_classes", String, **latched),
            "tf": rospy.Publisher("/tf", TFMessage, queue_size=50),
            "camera_info": rospy.Publisher("/camera/color/camera_info", CameraInfo, queue_size=5),
            "depth": rospy.Publisher("/camera/aligned_depth_to_color/image_raw", Image,
                                     queue_size=5),
            "ids": rospy.Publisher("/camera/instance_ids", Image, queue_size=5),
            "lidar": rospy.Publisher("/lidar/points", PointCloud2, queue_size=5),
        }  # fmt: skip
        got: list[Any] = []
        rospy.Subscriber("/artmap/markers", MarkerArray, got.append)
        wait_for(lambda: all(p.get_num_connections() > 0 for p in pubs.values()),
                 "the node's subscriptions")  # fmt: skip

        def publish(rendered: list) -> None:
            first = _messages(frame_values(rendered[0]))
            pubs["tf_static"].publish(first["tf_static"])  # latched
            pubs["labels"].publish(first["labels"])
            for r in rendered:
                msgs = _messages(frame_values(r))
                pubs["tf"].publish(msgs["tf"])
                pubs["camera_info"].publish(msgs["camera_info"])
                for key in ("depth", "lidar", "ids"):
                    pubs[key].publish(msgs[key])
                time.sleep(FRAME_PERIOD_S)

        # the loop twice (2 s apart): the node drops a frame that arrives while it is still busy
        # (its first frames load the numba kernels), and one loop gives a person only 8
        # detections of 14 frames, so two dropped frames left it short of stability
        publish(render(14))
        publish(render(14, start=T0 + 2 * S))

        def stable_markers() -> bool:
            return bool(got) and any(m.ns == "stable" for m in got[-1].markers)

        wait_for(stable_markers, "stable artifact markers")
        spheres = [m for m in got[-1].markers if m.ns == "stable"]
        labels = [m for m in got[-1].markers if m.ns == "stable_labels"]
        assert spheres and len(labels) == len(spheres)
        assert all(m.header.frame_id == "map" and m.scale.x > 0 for m in spheres)

        save = rospy.ServiceProxy("/artmap/save", Trigger)
        save.wait_for_service(30)

        def others_mapped() -> bool:  # the stabilizer thread promotes them on its own period
            assert save().success
            return any(a.class_name in ("person", "plant") for a in load_map(out).artifacts)

        wait_for(others_mapped, "a person or plant of the first loop in the saved map")
        before = load_map(out)
        others = [a for a in before.artifacts if a.class_name in ("person", "plant")]

        # a runtime class change: only chairs and couches are mapped from now on
        rospy.set_param("/artmap/classes", "couch,chair")
        reload = rospy.ServiceProxy("/artmap/reload_classes", Trigger)
        reload.wait_for_service(30)
        assert reload().success
        second = T0 + 10 * S  # a second loop, 10 s later (the same objects seen again)
        publish(render(14, start=second))

        def chairs_seen_again() -> bool:
            assert save().success
            return any(a.last_seen >= second for a in load_map(out).artifacts)

        wait_for(chairs_seen_again, "the second loop's observations")
        node.send_signal(signal.SIGTERM)
        node.wait(60)
        m = load_map(out)
        # the second loop shows the same objects (chair 7, couch 12, person 8, plant 9
        # detections in 14 frames), but after the change only chairs and couches are observed:
        # the persons and plants mapped before keep their observations and last stamps, and
        # every observation stamped in the second loop belongs to a chair or a couch
        late = {a.class_name for a in m.artifacts if a.last_seen >= second}
        assert late and late <= {"chair", "couch"}
        kept = {a.id: (a.observations, a.last_seen) for a in m.artifacts}
        for a in others:
            assert a.last_seen < second and kept.get(a.id, (0, 0))[0] >= a.observations
    finally:
        if node.poll() is None:
            node.kill()
            node.wait(10)
        log.close()
        print((tmp_path / "node.log").read_text()[-3000:])
