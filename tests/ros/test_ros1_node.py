"""Integration: the ROS 1 node against a real roscore (skipped when ROS 1 is not installed).

Starts ``roscore`` on a free port, the node as a subprocess, publishes a short
simulated sequence, and checks the MarkerArray and the YAML saved on SIGTERM.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from artmap.io.map_yaml import load_map

from ._frames import frame_values, render


def _rospy() -> Any:
    try:
        from artmap.ros._env import import_rospy

        return import_rospy()
    except Exception:
        return None


rospy = _rospy()
pytestmark = [
    pytest.mark.skipif(
        rospy is None, reason="ROS 1 (rospy) is not installed; see scripts/ci_ros.sh"
    ),
    pytest.mark.skipif(shutil.which("roscore") is None, reason="roscore is not installed"),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(pred: Any, timeout: float, what: str) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory: pytest.TempPathFactory):
    home = tmp_path_factory.mktemp("ros_home")
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_HOSTNAME="127.0.0.1",
               ROS_HOME=str(home), ROS_LOG_DIR=str(home / "log"))  # fmt: skip
    env.pop("ROS_IP", None)
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
    os.environ.update(
        {k: env[k] for k in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR")}
    )
    import rosgraph

    def up() -> bool:
        try:
            rosgraph.Master("/artmap_test").getPid()
            return True
        except Exception:
            return False

    try:
        _wait(up, 30, "roscore")
        rospy.init_node("artmap_test", anonymous=True, disable_signals=True)
        yield env
    finally:
        rospy.signal_shutdown("test done")
        os.killpg(core.pid, signal.SIGINT)
        try:
            core.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(core.pid, signal.SIGKILL)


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


def test_node_publishes_markers_and_saves_on_sigterm(ros_env: dict, tmp_path: Path) -> None:
    from sensor_msgs.msg import CameraInfo, Image, PointCloud2
    from std_msgs.msg import String
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    out = tmp_path / "artifacts.yaml"
    node_env = dict(ros_env, PYTHONUNBUFFERED="1")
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
        _wait(lambda: all(pubs[k].get_num_connections() > 0 for k in ("ids", "depth", "lidar",
                                                                   "camera_info")),
              60, "the node's subscriptions")  # fmt: skip
        rendered = render(14)
        first = _messages(frame_values(rendered[0]))
        pubs["tf_static"].publish(first["tf_static"])
        pubs["labels"].publish(first["labels"])
        time.sleep(0.5)
        for r in rendered:
            msgs = _messages(frame_values(r))
            pubs["tf"].publish(msgs["tf"])
            pubs["camera_info"].publish(msgs["camera_info"])
            time.sleep(0.02)
            for key in ("depth", "lidar", "ids"):
                pubs[key].publish(msgs[key])
            time.sleep(0.25)

        def stable_markers() -> bool:
            return bool(got) and any(m.ns == "stable" for m in got[-1].markers)

        _wait(stable_markers, 20, "stable artifact markers")
        spheres = [m for m in got[-1].markers if m.ns == "stable"]
        labels = [m for m in got[-1].markers if m.ns == "stable_labels"]
        assert spheres and len(labels) == len(spheres)
        assert all(m.header.frame_id == "map" and m.scale.x > 0 for m in spheres)

        rospy.set_param("/artmap/classes", "couch,chair")
        reload = rospy.ServiceProxy("/artmap/reload_classes", Trigger)
        reload.wait_for_service(10)
        assert reload().success
        node.send_signal(signal.SIGTERM)
        node.wait(30)
        m = load_map(out)
        assert m.artifacts
        assert {a.class_name for a in m.artifacts} <= {"chair", "person", "plant", "couch"}
    finally:
        if node.poll() is None:
            node.kill()
            node.wait(10)
        log.close()
        print((tmp_path / "node.log").read_text()[-3000:])
