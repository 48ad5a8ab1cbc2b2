"""``artmap doctor``: one synthetic recording per injected fault, each named by its check.

The recordings are written here with ``rosbags`` from the synthetic room
(:mod:`artmap.sim.synthetic`): an RGB-D camera (640x480, fx 337) and a 16-ring
lidar on a robot driving 0.28 m per frame, one frame per second. Stamps are
whole seconds, so a 0.3 s lidar lag is not hidden by a nearer scan.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from artmap.io.recording import RecordingConfig
from artmap.io.recording.doctor import EXIT_FAILED, DoctorReport, diagnose_recording
from artmap.io.recording.messages import (
    array_to_image_fields,
    intrinsics_to_camera_info_fields,
    matrix_to_quaternion,
    xyz_to_pointcloud2_fields,
)
from artmap.io.recording.writer import RecordingWriter, header
from artmap.sim.synthetic import example_path, example_scene
from tests import _data as data

N = 6
Get = Callable[..., Path]  # the recording fixture: fault name -> recording
T0 = 1_700_000_000 * 10**9
#: the map frame of the y-down fault: x_new = x, y_new = -z, z_new = y
R_YDOWN = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0],
                    [0.0, 0.0, 0.0, 1.0]])  # fmt: skip


def _yaw(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _tf(parent: str, child: str, stamp: int, T: np.ndarray) -> dict:
    x, y, z, w = matrix_to_quaternion(T[:3, :3])
    tx, ty, tz = (float(v) for v in T[:3, 3])
    return {"header": header(stamp, parent), "child_frame_id": child,
            "transform": {"translation": {"x": tx, "y": ty, "z": tz},
                          "rotation": {"x": x, "y": y, "z": z, "w": w}}}  # fmt: skip


@pytest.fixture(scope="module")
def rig_frames() -> tuple:
    scene = example_scene(seed=0)
    poses = list(example_path(60))[:N]
    return [scene.render(T, stamp=T0 + i * 10**9) for i, T in enumerate(poses)], scene.rig


def write_rig(path: Path, rendered: tuple, fault: str | None = None) -> Path:
    """The clean recording, or one with ``fault`` injected."""
    frames, rig = rendered
    T_base_lidar = rig.T_base_lidar @ (_yaw(3.0) if fault == "extrinsic" else np.eye(4))
    with RecordingWriter(path) as w:
        statics = [_tf("base_link", "lidar", T0, T_base_lidar)]
        T_base_camera = rig.T_base_camera
        if fault == "body_frame":  # the camera's body frame (x forward, z up) given as optical
            T_base_camera = np.eye(4)
            T_base_camera[:3, 3] = rig.T_base_camera[:3, 3]
        if fault != "missing_tf":
            statics.append(_tf("base_link", "camera_color_optical_frame", T0, T_base_camera))
        w.write("/tf_static", "tf2_msgs/msg/TFMessage", T0, {"transforms": statics})
        for r in frames:
            f, t = r.frame, r.frame.stamp
            T_map_base = R_YDOWN @ f.T_map_base if fault == "y_down" else f.T_map_base
            w.write("/tf", "tf2_msgs/msg/TFMessage", t,
                    {"transforms": [_tf("map", "base_link", t, T_map_base)]})  # fmt: skip
            if fault == "bad_tf" and t == T0:  # a zero quaternion: not a rotation
                bad = _tf("map", "base_link", t + 1, T_map_base)
                bad["transform"]["rotation"] = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}
                w.write("/tf", "tf2_msgs/msg/TFMessage", t + 1, {"transforms": [bad]})
            cam = header(t, "camera_color_optical_frame")
            info = {"header": cam, **intrinsics_to_camera_info_fields(f.intrinsics)}
            if fault == "info_size":  # a CameraInfo of the half-size stream
                info |= {"width": 320, "height": 240}
            if fault == "distortion":
                info["D"] = np.array([0.1, -0.05, 0.0, 0.0, 0.0])
            if fault != "no_camera_info":
                w.write("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", t, info)
            rgb = np.full((*f.intrinsics.shape, 3), 128, np.uint8)
            w.write("/camera/color/image_raw", "sensor_msgs/msg/Image", t,
                    {"header": cam, **array_to_image_fields(rgb, "rgb8")})  # fmt: skip
            if fault == "mm_as_m":  # millimetres, read with depth_scale 1 (see the test)
                img = array_to_image_fields(np.round(f.depth * 1000).astype(np.uint16), "16UC1")
            elif fault == "tum_scale":  # 1/5000 m units, read with the default 0.001
                img = array_to_image_fields(np.round(f.depth * 5000).astype(np.uint16), "16UC1")
            elif fault == "mm_float":  # millimetres in a 32FC1 image (declared metres)
                img = array_to_image_fields(f.depth * 1000, "32FC1")
            else:
                img = array_to_image_fields(f.depth, "32FC1")
            w.write("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image", t,
                    {"header": cam, **img})  # fmt: skip
            t_scan = t + 300_000_000 if fault == "lidar_lag" else t
            pc = xyz_to_pointcloud2_fields(f.lidar_points)
            pc["fields"] = [{"name": n, "offset": o, "datatype": d, "count": c}
                            for n, o, d, c in pc["fields"]]  # fmt: skip
            w.write("/lidar/points", "sensor_msgs/msg/PointCloud2", t_scan,
                    {"header": header(t_scan, "lidar"), **pc})  # fmt: skip
    return path


def _show(report: DoctorReport) -> str:
    return "\n".join(f"{c.name}: {c.verdict}: {c.message}" for c in report.checks)


@pytest.fixture(scope="module")
def recording(rig_frames: tuple, tmp_path_factory: pytest.TempPathFactory) -> Get:
    folder = tmp_path_factory.mktemp("doctor")
    written: dict[str, Path] = {}

    def get(fault: str | None = None) -> Path:
        name = fault or "clean"
        if name not in written:
            written[name] = write_rig(folder / f"{name}.mcap", rig_frames, fault)
        return written[name]

    return get


@pytest.fixture(scope="module")
def clean(recording: Get) -> DoctorReport:
    return diagnose_recording(recording())


def _cli(args: list[str]) -> int:
    from artmap.cli import main as cli

    return cli.main(["doctor", *args])


# ----------------------------------------------------------------------------- clean


def test_clean_recording_is_all_ok(clean: DoctorReport, recording: Get, tmp_path: Path) -> None:
    assert [c.verdict for c in clean.checks] == ["ok"] * len(clean.checks), _show(clean)
    assert {c.name for c in clean.checks} >= {
        "topics", "camera info", "depth", "extrinsic", "tf camera", "tf lidar", "up axis",
        "sync depth", "sync lidar", "skips",
    }  # fmt: skip
    roles = {t.name: t.role for t in clean.topics}
    assert roles["/camera/color/image_raw"] == "rgb" and roles["/lidar/points"] == "lidar"
    assert roles["/camera/aligned_depth_to_color/image_raw"] == "depth"
    # one message per second: rates are 1 Hz; the single /tf_static message has none
    rates = {t.name: t.rate_hz for t in clean.topics}
    assert rates["/lidar/points"] == pytest.approx(1.0) and rates["/tf_static"] is None
    assert clean.images == N and clean.processed == N and clean.skipped == {}
    # the extrinsic is right: the search finds nothing better than identity
    ext = clean.check("extrinsic").details
    assert ext["correction_deg"] < 0.5 and ext["correction_m"] < 0.02
    assert abs(ext["median_m"]) < 0.01 and ext["edge_fraction"] < 0.1
    up = clean.check("up axis").details
    assert up["tilt_deg"] == pytest.approx(0.0, abs=1e-6)  # the rig's camera is level
    assert up["camera_down_in_map"] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)

    out = tmp_path / "report.json"
    assert _cli([str(recording()), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["verdict"] == "ok" and len(doc["checks"]) == len(clean.checks)


# ----------------------------------------------------------------------------- one fault each


@pytest.mark.parametrize(
    ("fault", "depth_scale", "median", "suggested", "says"),
    [
        # 16UC1 millimetres read with depth_scale 1: the median is 1000x the clean one
        ("mm_as_m", 1.0, 1000.0, 0.001, "the values look like millimetres: set depth_scale: 0.001"),
        # TUM-style 1/5000 m read as millimetres: 5x too far
        ("tum_scale", 0.001, 5.0, 0.0002, "look like 1/5000 m (TUM): set depth_scale: 0.0002"),
        # 32FC1 is metres by definition: depth_scale cannot fix it
        ("mm_float", 0.001, 1000.0, 0.001, "depth_scale applies to 16UC1 only"),
    ],
)
def test_depth_in_the_wrong_unit(
    recording: Get, clean: DoctorReport, fault: str, depth_scale: float, median: float,
    suggested: float, says: str,
) -> None:  # fmt: skip
    report = diagnose_recording(recording(fault), RecordingConfig(depth_scale=depth_scale))
    depth = report.check("depth")
    assert depth.verdict == "fail" and says in depth.message, depth.message
    assert depth.details["suggested_depth_scale"] == suggested
    clean_median = clean.check("depth").details["median_m"]
    assert depth.details["median_m"] == pytest.approx(median * clean_median, rel=1e-3)
    assert depth.details["lidar_over_depth"] == pytest.approx(1.0 / median, rel=0.02)
    if fault == "mm_as_m":  # 1000 x the clean 2.36 m, in "metres"
        assert f"median {1000 * clean_median:.0f} m (x depth_scale 1)" in depth.message
    # the extrinsic check runs on the depth as it should be, and passes
    assert report.check("extrinsic").verdict == "ok"
    assert report.exit_code() == EXIT_FAILED


def test_missing_tf_link(recording: Get) -> None:
    report = diagnose_recording(recording("missing_tf"))
    tf = report.check("tf camera")
    assert tf.verdict == "fail"
    assert "map -> camera_color_optical_frame: missing for every image" in tf.message
    assert "'camera_color_optical_frame' is not in the TF tree" in tf.message
    assert "TF frames: base_link, lidar, map" in tf.message
    skips = report.check("skips")
    assert skips.verdict == "fail"
    assert (
        skips.message
        == f"all {N} images would be skipped: no TF map -> camera_color_optical_frame ({N})"
    )
    assert _cli([str(recording("missing_tf"))]) == EXIT_FAILED


def test_lidar_lag(recording: Get) -> None:
    report = diagnose_recording(recording("lidar_lag"))
    sync = report.check("sync lidar")
    assert sync.verdict == "fail", _show(report)
    # every scan is stamped 0.3 s after its image; the next image is 0.7 s away
    assert sync.details["median_s"] == pytest.approx(0.3, abs=1e-9)
    assert sync.details["fraction_within"] == 0.0
    assert "lidar - image: median +0.300 s" in sync.message and "tolerance 0.06 s" in sync.message
    assert "if the stamps are right, set sync.lidar_tolerance_s to 0.31;" in sync.message
    assert report.check("sync depth").verdict == "ok"
    skips = report.check("skips")  # mapped, silently without lidar: the doctor says so
    assert skips.verdict == "warn" and f"used without lidar ({N})" in skips.message


def test_extrinsic_off_by_3_degrees(recording: Get) -> None:
    report = diagnose_recording(recording("extrinsic"))
    ext = report.check("extrinsic")
    assert ext.verdict == "fail", _show(report)
    # the lidar is turned 3 deg about the base's z, which is the camera's -y
    assert 2.0 <= ext.details["correction_deg"] <= 4.0
    assert "about camera y (yaw)" in ext.message
    assert "check the TF camera_color_optical_frame -> lidar" in ext.message
    assert ext.details["relative_error_after"] < 0.8 * ext.details["relative_error_before"]
    # whether artmap map's own refinement (3 deg / 5 cm by default) can take it
    within = ext.details["correction_deg"] <= 3.0 and ext.details["correction_m"] <= 0.05
    assert ("corrects this much itself" in ext.message) is within, ext.message
    assert ("more than artmap map corrects itself (lidar.extrinsic_refinement: 3 deg, 5 cm"
            in ext.message) is not within  # fmt: skip
    others = [c for c in report.checks if c.name != "extrinsic"]
    assert all(c.verdict == "ok" for c in others), _show(report)


def test_y_down_map(recording: Get) -> None:
    report = diagnose_recording(recording("y_down"))
    up = report.check("up axis")
    assert up.verdict == "fail"
    assert "map's up axis looks like -y (a y-down, camera-style map), not +z" in up.message
    # R_YDOWN takes the camera's down (0, 0, -1) in the z-up map to (0, 1, 0)
    assert up.details["camera_down_in_map"] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    assert up.details["tilt_deg"] == pytest.approx(90.0)


def test_body_frame_as_camera_frame(recording: Get) -> None:
    up = diagnose_recording(recording("body_frame")).check("up axis")
    assert up.verdict == "fail"
    assert "camera_color_optical_frame's z axis points up in map: it looks like a body frame" in (
        up.message
    )


def test_unreadable_recording_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert _cli([str(tmp_path / "missing.bag")]) == 7  # RecordingError's exit code
    assert "no such file or folder" in capsys.readouterr().err


def test_no_camera_info(recording: Get) -> None:
    report = diagnose_recording(recording("no_camera_info"))
    info = report.check("camera info")
    assert info.verdict == "fail" and "no sensor_msgs/CameraInfo topic" in info.message
    skips = report.check("skips")
    assert skips.verdict == "fail" and "artmap map stops" in skips.message
    assert "has no sensor_msgs/CameraInfo topic" in skips.message
    # the run stops before reading, but the doctor still reads the rest
    assert report.check("depth").verdict == "ok" and report.check("sync lidar").verdict == "ok"
    assert report.check("tf camera").verdict == "ok"  # from the image's frame id


@pytest.mark.parametrize(
    ("fault", "verdict", "says"),
    [
        ("info_size", "fail", "image is 640x480, CameraInfo 320x240: every frame is skipped"),
        ("distortion", "warn", "distortion D=[0.1, -0.05, 0.0, 0.0, 0.0] is ignored"),
    ],
)
def test_camera_info_problems(recording: Get, fault: str, verdict: str, says: str) -> None:
    info = diagnose_recording(recording(fault)).check("camera info")
    assert info.verdict == verdict and says in info.message, info.message


def test_invalid_tf_message(recording: Get) -> None:
    report = diagnose_recording(recording("bad_tf"))
    tf = report.check("tf camera")
    assert tf.verdict == "warn" and "1 invalid TF messages (NaN, zero quaternion)" in tf.message
    assert report.notes == {"invalid TF message dropped": 1}  # what artmap map counts
    assert "partial: invalid TF message dropped (1)" in report.check("skips").message


def test_corrupt_chunk(recording: Get, clean: DoctorReport, tmp_path: Path) -> None:
    assert clean.check("integrity").details["corrupt"] == 0
    data = bytearray(recording().read_bytes())
    mid = len(data) // 2
    data[mid : mid + 4096] = bytes(4096)  # zeros over a chunk's compressed payload
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    check = diagnose_recording(bad).check("integrity")
    assert check.verdict == "warn" and check.details["corrupt"] == 1, check.message
    assert f"1 of {check.details['chunks']} chunks corrupt" in check.message


def test_strict_exit_on_warnings(recording: Get) -> None:
    report = diagnose_recording(recording("distortion"))
    assert report.verdict == "warn"
    assert report.exit_code() == 0 and report.exit_code(strict=True) == EXIT_FAILED


# ----------------------------------------------------------------------------- other recordings


def test_instance_id_recording(ros1_bag: Path) -> None:
    """The simulator's export has no colour image: fine for instance-ids, a failure otherwise."""
    ids = diagnose_recording(ros1_bag, instance_ids=True)
    assert ids.verdict == "ok", _show(ids)
    assert "instance_ids=/camera/instance_ids" in ids.check("topics").message
    plain = diagnose_recording(ros1_bag)
    assert [c.name for c in plain.checks] == ["topics"]
    assert plain.check("topics").verdict == "fail"
    assert "has no colour image topic" in plain.check("topics").message


def test_real_ros2_bag_lacks_image_topics() -> None:
    bag = data.require("ros2-velodyne-packets-bag") / "1673400471837873222"
    report = diagnose_recording(bag)
    assert report.format == "ros2"
    topics = report.check("topics")
    assert topics.verdict == "fail" and "has no colour image topic" in topics.message
    assert [(t.name, t.msgtype, t.count) for t in report.topics] == [
        ("/velodyne_packets", "velodyne_msgs/msg/VelodyneScan", 4)
    ]
    assert _cli([str(bag)]) == EXIT_FAILED
