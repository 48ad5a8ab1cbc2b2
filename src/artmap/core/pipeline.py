"""The artifacts-mapping pipeline of the paper's Fig. 2, ROS- and I/O-agnostic.

``ArtifactsMapper.process(frame, detections)``: class filter -> one lidar
projection per frame -> per detection camera centroid X_C and lidar centroid
X_L -> fusion (Eq. 4-5) -> observation in the map frame with its view angle
(Eq. 6) -> artifacts manager (temporary buffer, stabilizer, stable buffer).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from artmap.core.artifact_map import ArtifactMap
from artmap.core.class_filter import ClassFilter
from artmap.core.estimation import (
    CentroidEstimate,
    LidarProjection,
    camera_centroid,
    exclusive_lidar_points,
    lidar_centroid,
)
from artmap.core.extrinsic_refinement import IDENTITY, ExtrinsicRefiner, make_refiner
from artmap.core.fusion import (
    Fused6,
    consistent3,
    fuse,
    fuse_information_floats,
    surface_shift,
)
from artmap.core.geometry import (
    base_from_camera,
    wrap_angle,
)
from artmap.core.manager import ArtifactsManager
from artmap.core.occupancy import OccupancyMap
from artmap.core.params import MapperParams, UncertaintyParams
from artmap.core.static_map import Background, NoStaticMap, StaticMap
from artmap.core.types import Artifact, Detection, Frame, Observation, SensorSetup
from artmap.core.uncertainty import (
    Mat9,
    PoseNoise,
    Vec3,
    camera_covariance6,
    congruence,
    lidar_covariance6,
    sym3,
    sym_add,
    upper,
)
from artmap.errors import InputError

log = logging.getLogger(__name__)


@dataclass
class MapperStats:
    """What happened to the frames and detections a mapper was given (all counts)."""

    frames: int = 0
    frames_skipped: int = 0
    detections: int = 0
    filtered_class: int = 0
    filtered_score: int = 0
    filtered_truncated: int = 0
    invalid_detections: int = 0
    no_estimate: int = 0
    inconsistent: int = 0
    lidar_ground_fallbacks: int = 0
    lidar_filter_fallbacks: int = 0
    #: lidar returns dropped as lying on the occupancy map (``lidar.static_map``)
    lidar_static_returns: int = 0
    observations: int = 0
    skip_reasons: dict[str, int] = field(default_factory=dict)

    def skip(self, reason: str) -> None:
        """Count one skipped frame under ``reason``."""
        self.frames_skipped += 1
        self.skip_reasons[reason] = self.skip_reasons.get(reason, 0) + 1


def _touches_border(mask: np.ndarray, margin: int) -> bool:
    """Whether an (H, W) mask has a pixel within ``margin`` pixels of the image border."""
    return bool(
        mask[:margin].any()
        or mask[-margin:].any()
        or mask[:, :margin].any()
        or mask[:, -margin:].any()
    )


def _vec3(v: np.ndarray) -> Vec3:
    x, y, z = v.tolist()
    return x, y, z


def _mat9(M: np.ndarray) -> Mat9:
    """A (3, 3) block as nine Python floats, row-major."""
    (a, b, c), (d, e, f), (g, h, i) = M.tolist()
    return a, b, c, d, e, f, g, h, i


def _extents(est: CentroidEstimate) -> Vec3 | None:
    return None if est.extents is None else _vec3(np.asarray(est.extents, dtype=np.float64))


def _apply(R: Mat9, t: Vec3, v: Vec3) -> Vec3:
    """``R v + t``."""
    x, y, z = v
    return (
        R[0] * x + R[1] * y + R[2] * z + t[0],
        R[3] * x + R[4] * y + R[5] * z + t[1],
        R[6] * x + R[7] * y + R[8] * z + t[2],
    )


def _surface_corrected(c: Vec3, shift: float, L: Mat9) -> Vec3:
    """:func:`artmap.core.geometry.surface_corrected` with ``level`` on Python floats."""
    x, y, z = _apply(L, (0.0, 0.0, 0.0), c)
    n = math.hypot(x, z)
    if n >= 1e-9:
        s = shift / n
        x, z = x * (1.0 + s), z * (1.0 + s)
    return (
        L[0] * x + L[3] * y + L[6] * z,
        L[1] * x + L[4] * y + L[7] * z,
        L[2] * x + L[5] * y + L[8] * z,
    )


def _level_rotation(up: Vec3) -> Mat9:
    """:func:`artmap.core.geometry.level_rotation` on Python floats, bit for bit (the same
    operations in the same order as its numpy calls; ``tests/core/test_pipeline_fast.py``)."""
    n = math.sqrt(up[0] * up[0] + up[1] * up[1] + up[2] * up[2])
    y0, y1, y2 = -up[0] / n, -up[1] / n, -up[2] / n
    z0, z1, z2 = 0.0 - y2 * y0, 0.0 - y2 * y1, 1.0 - y2 * y2
    m = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    if m < 1e-6:  # looking along the up axis: keep the camera's x instead
        x0, x1, x2 = 1.0 - y0 * y0, 0.0 - y0 * y1, 0.0 - y0 * y2
        k = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        x0, x1, x2 = x0 / k, x1 / k, x2 / k
        return (x0, x1, x2, y0, y1, y2, x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0)
    z0, z1, z2 = z0 / m, z1 / m, z2 / m
    return (y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0, y0, y1, y2, z0, z1, z2)


class _View:
    """One frame's poses as Python floats, for its observations: the camera pose (R, t),
    the level rotation ``L``, the robot base (view angle, Eq. 6) and the pose noise."""

    __slots__ = ("L", "R", "Rb", "pose", "t", "t_inv", "yaw")

    def __init__(
        self,
        T_map_camera: np.ndarray,
        T_map_base: np.ndarray,
        level: Mat9,
        params: UncertaintyParams,
        pose_covariance: np.ndarray | None,
    ) -> None:
        (r0, r1, r2, tx), (r3, r4, r5, ty), (r6, r7, r8, tz), _ = T_map_camera.tolist()
        self.R: Mat9 = (r0, r1, r2, r3, r4, r5, r6, r7, r8)
        self.t: Vec3 = (tx, ty, tz)
        self.L = level
        (b0, b1, b2, bx), (b3, b4, b5, by), (b6, b7, b8, bz), _ = T_map_base.tolist()
        self.Rb: Mat9 = (b0, b1, b2, b3, b4, b5, b6, b7, b8)
        #: -R_b^T t_b: the base frame's origin term of the inverse pose
        self.t_inv: Vec3 = (
            -(b0 * bx + b3 * by + b6 * bz),
            -(b1 * bx + b4 * by + b7 * bz),
            -(b2 * bx + b5 * by + b8 * bz),
        )
        self.yaw = math.atan2(b3, b0)
        self.pose = PoseNoise(T_map_base, params, pose_covariance)

    def view_angle(self, p: Vec3) -> float:
        """:func:`artmap.core.geometry.view_angle` of a map-frame position."""
        R, t = self.Rb, self.t_inv
        x, y, z = p
        bx = R[0] * x + R[3] * y + R[6] * z + t[0]
        by = R[1] * x + R[4] * y + R[7] * z + t[1]
        return wrap_angle(self.yaw + math.atan2(by, bx))


class ArtifactsMapper:
    """Turns frames + detections into observations and maintains the artifact buffers.

    Args:
        params: all parameters (defaults from the paper).

    The stabilizer thread starts on construction when ``params.manager.stabilizer
    == "thread"``; call :meth:`finalize` (or :meth:`close`) to stop it.
    """

    def __init__(self, params: MapperParams | None = None) -> None:
        self.params = params or MapperParams()
        self.class_filter = ClassFilter(self.params.classes)
        self.manager = ArtifactsManager(self.params.manager, self.params.map_up)
        self.stats = MapperStats()
        self._finalized: list[Artifact] | None = None
        self._warned_up = False
        self._background: Background = NoStaticMap()
        #: per detection given to the last ``process`` call, in order, what became of it:
        #: "observation", "invalid" (mask shape, skipped), "low_score", "class_filtered",
        #: "truncated" (cut by the border), "inconsistent" (camera and lidar disagree) or
        #: "no_estimate" (no sensor gave a centroid)
        self.last_outcomes: list[str] = []
        self._uses_camera = self.params.sensors in (SensorSetup.CAMERA, SensorSetup.FUSION)
        self._uses_lidar = self.params.sensors in (SensorSetup.LIDAR, SensorSetup.FUSION)
        #: the lidar-camera extrinsic refined on the first frames (lidar.extrinsic_refinement)
        self.extrinsic: ExtrinsicRefiner = make_refiner(
            self.params.lidar.extrinsic_refinement, self._uses_camera and self._uses_lidar
        )
        up_map = np.asarray(self.params.map_up, dtype=np.float64)
        self._up_map = up_map / np.linalg.norm(up_map)
        if self.params.manager.stabilizer == "thread":
            self.manager.start()

    # ------------------------------------------------------------------ Fig. 2
    def process(
        self,
        frame: Frame,
        detections: Sequence[Detection],
        *,
        on_error: Literal["raise", "skip"] = "raise",
    ) -> list[Observation]:
        """Map one frame: returns the observations (map frame) it produced.

        Args:
            frame: the synchronised depth / lidar / pose snapshot.
            detections: instance-segmentation results on ``frame``'s image.
            on_error: ``"raise"`` raises :class:`InputError` for a detection whose
                mask does not match the image; ``"skip"`` logs, counts and skips it.
        """
        self.stats.frames += 1
        outcomes: list[str] = []
        self.last_outcomes = outcomes
        checked = self._checked(frame, detections, on_error, outcomes)
        wanted = self._wanted(checked, outcomes)
        up = self._up_in_camera(frame)
        projection = self._lidar_projection(frame, up)
        projection = self._on_static_map(projection, frame)
        observations = self._observe(frame, wanted, up, projection, outcomes) if wanted else []
        self.stats.observations += len(observations)
        self.manager.update(observations)
        if self.params.manager.stabilizer == "inline":
            self.manager.stabilize()
        return observations

    def _observe(
        self,
        frame: Frame,
        wanted: list[tuple[int, Detection]],
        up: np.ndarray,
        projection: LidarProjection,
        outcomes: list[str],
    ) -> list[Observation]:
        """The observations of the detections ``wanted`` (non-empty) on ``frame``."""
        depth = frame.depth_metres() if self._uses_camera else None
        # the horizontal of this view (a tilted camera's too)
        L = _level_rotation(_vec3(up))
        level = np.array(L).reshape(3, 3)
        objects = projection.without_ground()
        T_map_base = (
            frame.T_map_base
            if frame.T_map_base is not None
            else base_from_camera(frame.T_map_camera)
        )
        observations = []
        margin = self.params.border_margin_px
        own = exclusive_lidar_points(objects, [d.mask for _, d in wanted], self.params.lidar)
        view = _View(
            frame.T_map_camera, T_map_base, L, self.params.uncertainty, frame.pose_covariance
        )
        for (i, det), visible in zip(wanted, own, strict=True):
            partial = margin > 0 and _touches_border(det.mask, margin)
            if partial and self.params.truncated_views == "drop":
                self.stats.filtered_truncated += 1
                outcomes[i] = "truncated"
                continue
            x_c = self._camera_centroid(frame, depth, det, level)
            x_l = (
                lidar_centroid(visible, det.mask, self.params.lidar, projection, level)
                if len(projection)
                else None
            )
            if x_l is not None and x_l.fallback is not None:
                if x_l.fallback == "ground":
                    self.stats.lidar_ground_fallbacks += 1
                else:
                    self.stats.lidar_filter_fallbacks += 1
            c = None if x_c is None else _vec3(x_c.centroid)
            li = None if x_l is None else _vec3(x_l.centroid)
            if (
                self.params.sensors is SensorSetup.FUSION
                and x_c is not None
                and x_l is not None
                and c is not None
                and li is not None
                and not consistent3(c, li, x_c.radius, x_l.radius, self.params.fusion)
            ):
                self.stats.inconsistent += 1  # the sensors saw different things
                outcomes[i] = "inconsistent"
                continue
            fused = self._fuse(frame, (x_c, x_l), (c, li))
            if fused is None:
                self.stats.no_estimate += 1
                outcomes[i] = "no_estimate"
                continue
            outcomes[i] = "observation"
            observations.append(self._observation(frame, det, fused, (c, li), view, partial, i))
        return observations

    # ------------------------------------------------------------------ steps
    def _fuse(
        self,
        frame: Frame,
        estimates: tuple[CentroidEstimate | None, CentroidEstimate | None],
        centroids: tuple[Vec3 | None, Vec3 | None],
    ) -> Fused6 | None:
        """Eq. (4)-(5) (``fusion.mode: paper``) or fusion by information, with the fused
        centroid's covariance (camera frame; for the paper's bands ``xi^2 S_C + (1 - xi)^2
        S_L``); ``estimates``: (X_C, X_L), ``centroids``: their centroids as floats."""
        x_c, x_l = estimates
        c, li = centroids
        u = self.params.uncertainty
        cov_c = (
            None
            if x_c is None or c is None
            else camera_covariance6(c, _extents(x_c), frame.intrinsics.fx, u)
        )
        cov_l = None if x_l is None or li is None else lidar_covariance6(li, _extents(x_l), u)
        fusion = self.params.fusion
        if fusion.mode == "information":
            return fuse_information_floats(
                x_c, x_l, c, li, cov_c, cov_l, self.params.sensors, fusion
            )
        fused = fuse(x_c, x_l, self.params.sensors, fusion)
        if fused is None:
            return None
        xi = fused.weight
        cov = np.zeros((3, 3))
        if xi > 0 and cov_c is not None:
            cov += xi * xi * sym3(cov_c)
        if xi < 1 and cov_l is not None:
            cov += (1.0 - xi) ** 2 * sym3(cov_l)
        return Fused6(
            _vec3(fused.centroid),
            fused.radius,
            fused.distance,
            fused.sensors,
            fused.weight,
            fused.cross_radius,
            upper(cov),
        )

    def _checked(
        self,
        frame: Frame,
        detections: Sequence[Detection],
        on_error: str,
        outcomes: list[str],
    ) -> list[tuple[int, Detection]]:
        if not isinstance(frame, Frame):
            raise InputError(f"process: expected a Frame, got {type(frame).__name__}")
        if detections is None or isinstance(detections, (str, bytes)):
            raise InputError(
                f"process: expected a sequence of Detection, got {type(detections).__name__}"
            )
        shape = frame.intrinsics.shape
        good = []
        for i, det in enumerate(detections):
            outcomes.append("pending")
            if not isinstance(det, Detection):
                raise InputError(f"detection {i}: expected a Detection, got {type(det).__name__}")
            if det.mask.shape != shape:
                msg = f"detection {i} ({det.class_name}): mask shape {det.mask.shape} != image shape {shape}"
                if on_error == "raise":
                    raise InputError(msg)
                log.warning("skipping %s", msg)
                self.stats.invalid_detections += 1
                outcomes[i] = "invalid"
                continue
            good.append((i, det))
        self.stats.detections += len(good)
        return good

    def _wanted(
        self, detections: list[tuple[int, Detection]], outcomes: list[str]
    ) -> list[tuple[int, Detection]]:
        """The score threshold and the runtime class filter."""
        scored = []
        for i, d in detections:
            if d.score >= self.params.min_score:
                scored.append((i, d))
            else:
                outcomes[i] = "low_score"
        self.stats.filtered_score += len(detections) - len(scored)
        kept = {id(d) for d in self.class_filter.apply([d for _, d in scored])}
        wanted = []
        for i, d in scored:
            if id(d) in kept:
                wanted.append((i, d))
            else:
                outcomes[i] = "class_filtered"
        self.stats.filtered_class += len(scored) - len(wanted)
        return wanted

    def _lidar_projection(self, frame: Frame, up: np.ndarray) -> LidarProjection:
        if not self._uses_lidar or frame.lidar_points is None or frame.T_camera_lidar is None:
            return LidarProjection.empty()
        T_camera_lidar = frame.T_camera_lidar
        depth = frame.depth_metres() if self.extrinsic.wants_frames else None
        if depth is not None:
            pts = np.asarray(frame.lidar_points, dtype=np.float64)[:, :3]
            self.extrinsic.offer(
                pts @ T_camera_lidar[:3, :3].T + T_camera_lidar[:3, 3], depth, frame.intrinsics
            )
        if self.extrinsic.correction is not IDENTITY:
            T_camera_lidar = self.extrinsic.correction @ T_camera_lidar
        return LidarProjection.from_scan(
            frame.lidar_points,
            T_camera_lidar,
            frame.intrinsics,
            self.params.lidar,
            up=up,
        )

    def _up_in_camera(self, frame: Frame) -> np.ndarray:
        """The map's up axis in the camera optical frame; warns once when the camera's
        optical y axis (down for a level camera) is far from -up."""
        up = frame.T_map_camera[:3, :3].T @ self._up_map
        if not self._warned_up and up[1] > -0.866:  # optical y more than 30 deg from -up
            self._warned_up = True
            log.warning(
                "the camera's optical y axis is %.0f deg from the map's down direction "
                "(map_up %s): a map frame that is not z-up (e.g. a camera frame, y down) "
                "mislabels the ground and the horizontal; set map_up in the config",
                math.degrees(math.acos(max(-1.0, min(1.0, -float(up[1]))))),
                list(self.params.map_up),
            )
        return up

    def _camera_centroid(
        self, frame: Frame, depth: np.ndarray | None, det: Detection, level: np.ndarray
    ) -> CentroidEstimate | None:
        if depth is None:
            return None
        return camera_centroid(
            det.mask, depth, frame.intrinsics, self.params.fusion.min_c, self.params.camera, level
        )

    def _observation(
        self,
        frame: Frame,
        det: Detection,
        fused: Fused6,
        centroids: tuple[Vec3 | None, Vec3 | None],
        view: _View,
        partial: bool = False,
        detection_index: int = -1,
    ) -> Observation:
        """The observation (map frame) of one fused estimate; ``centroids``: X_C and X_L
        (camera frame, None where that sensor gave none) as floats.

        On Python floats (a few detections per frame: numpy's per-call overhead on
        3-vectors would be most of the cost), with the frame's poses from ``view``.
        """
        x_c, x_l = centroids
        centroid = fused.centroid
        if self.params.fusion.surface_offset > 0:
            shift = surface_shift(fused, self.params.fusion)
            centroid = _surface_corrected(centroid, shift, view.L)
        position = _apply(view.R, view.t, centroid)
        covariance = None
        if fused.covariance is not None:
            u = self.params.uncertainty
            s2 = (u.shape_fraction * fused.radius) ** 2
            a, b, c, d, e, f = sym_add(congruence(view.R, fused.covariance), view.pose.at(position))
            a, d, f = a + s2, d + s2, f + s2
            covariance = np.array([[a, b, c], [b, d, e], [c, e, f]])
        return Observation(
            class_name=det.class_name,
            position=np.array(position),
            radius=fused.radius,
            view_angle=view.view_angle(position),
            sensors=fused.sensors,
            distance=fused.distance,
            stamp=frame.stamp,
            score=det.score,
            camera_centroid=None if x_c is None else np.array(_apply(view.R, view.t, x_c)),
            lidar_centroid=None if x_l is None else np.array(_apply(view.R, view.t, x_l)),
            partial=partial,
            detection_index=detection_index,
            covariance=covariance,
        )

    # ------------------------------------------------------------------ static map
    def set_static_map(self, grid: OccupancyMap | None) -> None:
        """Use ``grid`` (the occupancy map the robot is localized in, map frame) to drop the
        lidar returns on its walls (``lidar.static_map``); None: no map (the default)."""
        p = self.params.lidar.static_map
        up = np.asarray(self.params.map_up, dtype=float)
        if grid is None or not p.enabled:
            self._background = NoStaticMap()
        elif not np.allclose(up / np.linalg.norm(up), (0.0, 0.0, 1.0)):
            log.warning("static map not used: it lies in the map's x-y plane, map_up is %s", up)
            self._background = NoStaticMap()
        else:
            self._background = StaticMap.from_occupancy(grid, p.margin, p.occupied_threshold)

    def _on_static_map(self, projection: LidarProjection, frame: Frame) -> LidarProjection:
        """The projection with its returns on the static map marked (and counted)."""
        marked = self._background.mark(projection, frame.T_map_camera)
        if marked is not projection and marked.ground is not None:
            before = 0 if projection.ground is None else int(projection.ground.sum())
            self.stats.lidar_static_returns += int(marked.ground.sum()) - before
        return marked

    # ------------------------------------------------------------------ class filter
    def set_classes(self, classes: Iterable[str] | None) -> None:
        """Change the mapped classes at run time (None: all)."""
        self.class_filter.set(classes)

    # ------------------------------------------------------------------ buffers
    def temporary_artifacts(self) -> list[Artifact]:
        """Snapshot of the temporary buffer."""
        return self.manager.temporary_artifacts()

    def stable_artifacts(self) -> list[Artifact]:
        """Snapshot of the stable buffer (after :meth:`finalize`: the merged map)."""
        return self.manager.stable_artifacts()

    def finalize(self) -> list[Artifact]:
        """Stop the stabilizer, run its last pass and the final XY merge; returns the stable map.

        Idempotent: a second call returns the same artifacts.
        """
        if self._finalized is None:
            self.manager.stop()
            if self.params.manager.merge_on_finalize:
                self.manager.merge_overlapping(self.params.manager.merge_distance_factor)
            self._finalized = sorted(self.manager.stable_artifacts(), key=lambda a: a.id)
        return list(self._finalized)

    def close(self) -> None:
        """Stop the stabilizer thread without the final merge."""
        self.manager.stop()

    def to_map(
        self, *, frame_id: str = "map", config: dict | None = None, generator: str = "artmap"
    ) -> ArtifactMap:
        """The current stable buffer (merged if finalized) as an :class:`ArtifactMap`."""
        artifacts = self._finalized if self._finalized is not None else self.stable_artifacts()
        return ArtifactMap.create(artifacts, frame_id=frame_id, config=config, generator=generator)

    def __enter__(self) -> ArtifactsMapper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
