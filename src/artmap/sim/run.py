"""One simulation run: a world instance driven through, sensed, detected and mapped.

The sensor data of a run are rendered once and fed to one mapper per sensor
configuration (camera / lidar / fusion), so the configurations are compared
on exactly the same frames and detections.

Timing: the camera (and the detector) run at ``camera.rate_hz``; the lidar
spins at ``lidar.rate_hz``, and each image is paired with the scan whose
stamp is nearest (the realistic profile's scans start at a random phase, are
stamped with a clock offset, and sweep while the robot moves). Only the scans
paired with an image are rendered.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from artmap.config import ArtmapConfig, with_overrides
from artmap.core.artifact_map import Environment
from artmap.core.geometry import invert_transform
from artmap.core.types import Artifact, Detection, FloatArray, Frame, SensorSetup
from artmap.eval.groundtruth import FAR_RANGE, GroundTruth, GroundTruthObject
from artmap.io.occupancy_map import grid_sha256
from artmap.run import Callback, RunState, SaveMap, Sink, SourceItem, run_frames
from artmap.sim.detector import SimulatedDetector
from artmap.sim.floorplan import world_occupancy
from artmap.sim.profile import SensorProfile
from artmap.sim.sensors import R_BODY_OPTICAL, Camera, Lidar, Scene, make_transform, rpy_matrix
from artmap.sim.trajectory import RobotMotion, Trajectory
from artmap.sim.world import SimObject, WorldInstance, instantiate
from artmap.sim.world_spec import Obstacle, WorldSpec

log = logging.getLogger(__name__)


@dataclass
class SetupResult:
    """What one sensor configuration's mapper produced."""

    setup: SensorSetup
    config: ArtmapConfig
    artifacts: list[Artifact]
    stats: dict[str, Any]
    map_data: Any  # ArtifactMap, saved with artmap.io.map_yaml
    mapping_s: float = 0.0
    #: artifact id -> the farthest sensor-to-object distance of its observations [m]
    #: (for the evaluation's farthest correctly mapped object)
    max_distances: dict[int, float] = field(default_factory=dict)


@dataclass
class RunResult:
    """A run's outputs: the ground truth and one result per sensor configuration."""

    world: WorldInstance
    profile: SensorProfile
    ground_truth: GroundTruth
    setups: dict[str, SetupResult]
    frames: int
    duration_s: float
    path_length_m: float
    timings: dict[str, float] = field(default_factory=dict)


def _mount(xyz: Sequence[float], rpy_deg: Sequence[float]) -> np.ndarray:
    r, p, y = (math.radians(a) for a in rpy_deg)
    return make_transform(rpy_matrix(r, p, y), xyz)


def _random_rotation(rng: np.random.Generator, angle_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = math.radians(angle_deg)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * Kx + (1 - math.cos(a)) * Kx @ Kx


def mapper_config(base: ArtmapConfig | None, setup: SensorSetup | str) -> ArtmapConfig:
    """``base`` with ``sensors`` set and the deterministic inline stabilizer."""
    return with_overrides(
        base or ArtmapConfig(),
        {"sensors": SensorSetup(setup).value, "manager.stabilizer": "inline"},
        "<simulation>",
    )


class SimulatedRig:
    """The robot's sensors in one world: the true and the reported mounts (with the
    profile's calibration error), the motion along the path and the timing of the scans."""

    def __init__(
        self, inst: WorldInstance, profile: SensorProfile, rngs: list[np.random.Generator]
    ) -> None:
        spec = inst.spec
        self.camera = Camera(profile.camera)
        self.lidar = Lidar(profile.lidar)
        self.traj = Trajectory(inst.plan, spec.path.speed, spec.path.turn_rate)
        self.motion = RobotMotion(self.traj, profile.pose, rngs[1])
        T_base_camera = _mount(spec.rig.camera.xyz, spec.rig.camera.rpy_deg)
        T_base_camera[:3, :3] = T_base_camera[:3, :3] @ R_BODY_OPTICAL
        self.T_base_camera = T_base_camera
        T_base_lidar = _mount(spec.rig.lidar.xyz, spec.rig.lidar.rpy_deg)
        cal = profile.calibration
        err = np.eye(4)
        err[:3, :3] = _random_rotation(rngs[2], cal.rotation_error_deg)
        d = rngs[2].normal(size=3)
        err[:3, 3] = cal.translation_error_m * d / np.linalg.norm(d)
        #: the lidar's true mount (with the calibration error) and what the mapper is told
        self.T_base_lidar_true = T_base_lidar @ err
        self.T_camera_lidar = invert_transform(T_base_camera) @ T_base_lidar
        self.period = 1.0 / profile.lidar.rate_hz
        self.phase = rngs[3].uniform(0, self.period) if profile.timing.random_phase else 0.0
        self.offset = profile.timing.lidar_clock_offset_s
        self.col_t = self.lidar.column_times()

    def scan_poses(self, tc: float) -> FloatArray:
        """The true lidar pose of each column of the scan paired with the image at ``tc``."""
        k = max(round((tc - self.phase - self.offset) / self.period), 0)
        t_start = self.phase + k * self.period
        poses = self.motion.true_poses(t_start + self.col_t) @ self.T_base_lidar_true
        return poses[0] if len(poses) == 1 else poses


class DetectionRanges:
    """Per object: how often it was detected, from how near / far, how often at FAR_RANGE
    (the ground truth's detection statistics)."""

    def __init__(self, inst: WorldInstance) -> None:
        n_obj = len(inst.objects) + 1
        self.count = np.zeros(n_obj, dtype=np.int64)
        self.min = np.full(n_obj, np.inf)
        self.max = np.zeros(n_obj)
        self.far = np.zeros(n_obj, dtype=np.int64)  # detections at FAR_RANGE (15-25 m)
        self.centroids = np.array([(0.0, 0.0, 0.0), *(o.centroid for o in inst.objects)])

    def move(self, inst: WorldInstance, t: float) -> None:
        """The moving objects' centroids at time ``t`` [s] (distances are to where they are)."""
        for o in inst.objects:
            if o.motion is not None:
                self.centroids[o.id] = o.at(t).centroid

    def add(self, object_id: int, camera_xyz: FloatArray) -> None:
        dist = float(np.linalg.norm(self.centroids[object_id] - camera_xyz))
        self.count[object_id] += 1
        self.min[object_id] = min(self.min[object_id], dist)
        self.max[object_id] = max(self.max[object_id], dist)
        self.far[object_id] += FAR_RANGE[0] <= dist <= FAR_RANGE[1]


class SimulatorSource:
    """A simulated run as a :class:`artmap.run.FrameSource`: rendered, detected, in time order.

    Each camera frame (at ``camera.rate_hz``) is rendered from the true pose, the scan
    nearest in time is rendered along the true motion (when ``uses_lidar``), the detector
    runs on the instance ids, and the frame carries the reported (noisy) poses.
    """

    def __init__(
        self,
        inst: WorldInstance,
        profile: SensorProfile,
        *,
        nthreads: int = 0,
        uses_lidar: bool = True,
        max_frames: int | None = None,
    ) -> None:
        self.inst = inst
        self.profile = profile
        self.uses_lidar = uses_lidar
        self.rngs = [np.random.default_rng([inst.seed, 1000 + k]) for k in range(8)]
        self.scene = Scene(inst, nthreads=nthreads)
        self.classes = {o.id: o.class_name for o in inst.objects}
        self.rig = SimulatedRig(inst, profile, self.rngs)
        self.detector = SimulatedDetector(profile.detector, self.classes, self.rngs[0])
        self.times = np.arange(0.0, self.rig.traj.duration + 1e-9, 1.0 / profile.camera.rate_hz)
        if max_frames is not None:
            self.times = self.times[:max_frames]
        self.total = len(self.times)
        self.ranges = DetectionRanges(inst)
        self.render_s = self.detect_s = 0.0

    def __iter__(self) -> Iterator[SourceItem]:
        rig, rngs = self.rig, self.rngs
        for tc in self.times:
            a = time.perf_counter()
            self.scene.set_time(float(tc))  # the moving objects where they are now
            self.ranges.move(self.inst, float(tc))
            T_true_camera = rig.motion.true_poses(np.array([tc]))[0] @ rig.T_base_camera
            img = rig.camera.render(self.scene, T_true_camera, rngs[4], self.classes)
            points = None
            if self.uses_lidar:
                points = rig.lidar.render(self.scene, rig.scan_poses(tc), rngs[5]).points
            b = time.perf_counter()
            dets = self.detector.detect(img.ids)
            self.detect_s += time.perf_counter() - b
            self.render_s += b - a
            for sd in dets:
                if sd.object_id > 0:
                    self.ranges.add(sd.object_id, T_true_camera[:3, 3])
            T_map_base = rig.motion.reported_pose(float(tc))
            frame = Frame(
                stamp=round(tc * 1e9),
                intrinsics=rig.camera.intrinsics,
                T_map_camera=T_map_base @ rig.T_base_camera,
                depth=img.depth,
                rgb=img.rgb,
                lidar_points=points,
                T_camera_lidar=rig.T_camera_lidar if points is not None else None,
                T_map_base=T_map_base,
            )
            yield SourceItem(frame.stamp, frame=frame, detections=[sd.detection for sd in dets])

    def ground_truth(self) -> GroundTruth:
        """The world's objects with their detection statistics, walls, floor and path."""
        inst, r = self.inst, self.ranges
        spec = inst.spec
        gt_objects = tuple(
            GroundTruthObject(
                id=o.id,
                class_name=o.class_name,
                position=o.centroid,
                radius=o.radius,
                size=o.size,
                yaw=o.yaw,
                detections=int(r.count[o.id]),
                detected_range=(float(r.min[o.id]), float(r.max[o.id])) if r.count[o.id] else None,
                detections_far=int(r.far[o.id]),
                path=None if o.motion is None else _walk_path(o),
            )
            for o in inst.objects
        )
        traj = self.rig.traj
        px, py, _ = traj.planar(np.arange(0.0, traj.duration, 1.0))
        return GroundTruth(
            objects=gt_objects,
            world=spec.name,
            seed=inst.seed,
            walls=tuple((w.start, w.end, w.thickness) for w in spec.walls),
            obstacles=tuple(_obstacle_record(o) for o in spec.obstacles),
            floor=(spec.floor.min, spec.floor.max),
            trajectory=np.stack([px, py], axis=1),
        )


def _walk_path(o: SimObject) -> tuple[tuple[float, float], ...]:
    """The polyline a moving object walks, one full cycle [m] (its ground truth)."""
    assert o.motion is not None
    return tuple((float(x), float(y)) for x, y in o.motion.cycle())


def _obstacle_record(o: Obstacle) -> dict[str, Any]:
    """An obstacle in the ground-truth file (for pictures); open ones also give their kind."""
    rec: dict[str, Any] = {"position": list(o.position), "size": list(o.size), "yaw": o.yaw}
    if o.kind != "box":
        rec.update(kind=o.kind, levels=o.shelf_levels())
    return rec


def simulate(
    world: WorldSpec | WorldInstance,
    profile: SensorProfile,
    *,
    seed: int = 0,
    setups: Sequence[SensorSetup | str] = (SensorSetup.FUSION,),
    config: ArtmapConfig | None = None,
    nthreads: int = 0,
    max_frames: int | None = None,
    on_frame: Callable[[int, int], None] | None = None,
    variants: dict[str, ArtmapConfig] | None = None,
    on_frame_data: Callable[[Frame, list[Detection]], None] | None = None,
    checkpoints: dict[str, str | Path] | None = None,
    checkpoint_every_s: float = 10.0,
    checkpoint_every_frames: int | None = 100,
) -> RunResult:
    """Run the simulation and the mappers.

    Args:
        world: a world spec (instantiated with ``seed``) or an instance.
        profile: the sensor profile.
        seed: seeds the world instance and every noise stream.
        setups: the sensor configurations to map with (same frames for all).
        config: the mapper configuration (``sensors`` is overridden per setup).
        nthreads: ray-casting threads (0: all cores).
        max_frames: stop after this many camera frames (tests).
        on_frame: progress callback ``(frame_index, total_frames)``.
        variants: extra mappers fed the same frames, by name -> full config (ablations);
            their results appear in ``RunResult.setups`` under the name.
        on_frame_data: called with each frame and its detections exactly as the mappers
            got them (e.g. to export the run as a recording).
        checkpoints: setup (or variant) name -> map file: that mapper's stable map is
            checkpointed there every ``checkpoint_every_s`` seconds or
            ``checkpoint_every_frames`` frames, so a killed run keeps its map (a failed
            checkpoint is a warning, see :meth:`artmap.mapper.Mapper.checkpoint`).
    """
    from artmap.mapper import Mapper

    inst = world if isinstance(world, WorldInstance) else instantiate(world, seed)
    t0 = time.perf_counter()
    mappers: dict[str, Mapper] = {
        SensorSetup(s).value: Mapper(mapper_config(config, s)) for s in setups
    }
    for name, cfg in (variants or {}).items():
        mappers[name] = Mapper(mapper_config(cfg, cfg.sensors))
    grid = world_occupancy(inst.spec)  # the robot is localized in the world's floor plan
    environment = Environment(inst.spec.name, grid_sha256(grid))
    for m in mappers.values():
        m.set_static_map(grid)
        m.environment = m.environment or environment
    uses_lidar = any(m.config.sensors is not SensorSetup.CAMERA for m in mappers.values())
    source = SimulatorSource(
        inst, profile, nthreads=nthreads, uses_lidar=uses_lidar, max_frames=max_frames
    )
    sinks: list[Sink] = [
        SaveMap(path, name=name, every_s=checkpoint_every_s, every_frames=checkpoint_every_frames,
                final=False)
        for name, path in (checkpoints or {}).items()
    ]  # fmt: skip
    if on_frame_data is not None:
        sinks.append(Callback(lambda st: on_frame_data(st.last.frame, st.last.detections)))
    if on_frame is not None:
        sinks.append(Callback(lambda st: on_frame(st.frames, st.total)))
    state = run_frames(source, mappers, sinks=sinks)
    return _run_result(source, mappers, state, t0)


def _max_distances(mapper: Any) -> dict[int, float]:
    """Stable artifact id -> the farthest distance it was observed from [m] (its track's
    ``max_distance``; after the final merge, the larger of the merged tracks')."""
    manager = getattr(mapper, "manager", None)  # a mapper without a manager records none
    return {} if manager is None else manager.max_distances()


def _run_result(
    source: SimulatorSource, mappers: dict[str, Any], state: RunState, t0: float
) -> RunResult:
    """The :class:`RunResult` of a finished run: each mapper's map, the ground truth, timings."""
    inst = source.inst
    results = {
        s: SetupResult(
            setup=mapper.config.sensors,
            config=mapper.config,
            artifacts=state.artifacts[s],
            stats=dict(mapper.stats.__dict__),
            map_data=mapper.to_map(),
            mapping_s=state.mapping_s[s],
            max_distances=_max_distances(mapper),
        )
        for s, mapper in mappers.items()
    }
    gt = source.ground_truth()
    total = time.perf_counter() - t0
    times = source.times
    log.info("simulated %s seed %d: %d frames in %.1f s", inst.spec.name, inst.seed, len(times),
             total)  # fmt: skip
    return RunResult(
        world=inst,
        profile=source.profile,
        ground_truth=gt,
        setups=results,
        frames=len(times),
        duration_s=float(times[-1]) if len(times) else 0.0,
        path_length_m=source.rig.traj.length,
        timings={
            "total_s": total,
            "render_s": source.render_s,
            "detect_s": source.detect_s,
            **{f"mapping_{k}_s": v for k, v in state.mapping_s.items()},
        },
    )
