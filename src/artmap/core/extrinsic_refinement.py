"""The lidar-camera extrinsic refined on the run's own frames (``lidar.extrinsic_refinement``).

A lidar-camera rotation error of 1 degree, common after a remount or a rough hand
calibration, moves a lidar return 35 cm sideways at 20 m. The mapper then reads far
objects' lidar centroids off the object (or off its mask altogether) however well the
rest of the pipeline does. The depth image is the reference the lidar points can be
checked against: a return at ``p_C = T_camera_lidar p_L`` should have the depth of the
pixel it projects to (Eq. 2), so the rigid correction ``C`` that best puts the kept
frames' returns on their depth fixes the extrinsic as ``T_camera_lidar' = C
T_camera_lidar`` (:func:`artmap.core.extrinsic_check.refine_extrinsic`: the truncated
mean relative depth residual, Powell within bounds).

:class:`DepthRefinement` keeps every ``every``-th frame with depth and a scan until it
has ``frames`` of them, fits ``C`` once and hands it out from then on; the frames before
are mapped with the extrinsic as given. A fit that lowers the residual by less than
``min_gain`` leaves the extrinsic as given (a correct calibration fits noise).
:class:`NoRefinement` is the do-nothing refiner (disabled, or no depth). No I/O.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Protocol

import numpy as np
import numpy.typing as npt

from artmap.core.extrinsic_check import (
    ExtrinsicFit,
    LidarDepthSample,
    depth_edges,
    refine_extrinsic,
)
from artmap.core.params import ExtrinsicRefinementParams
from artmap.core.types import CameraIntrinsics, FloatArray

log = logging.getLogger(__name__)

IDENTITY = np.eye(4)
IDENTITY.flags.writeable = False


class ExtrinsicRefiner(Protocol):
    """Refines ``T_camera_lidar`` from the frames it is offered."""

    @property
    def wants_frames(self) -> bool:
        """True while :meth:`offer` would use a frame (before the fit)."""
        ...

    @property
    def correction(self) -> FloatArray:
        """(4, 4) ``C``: the extrinsic to use is ``C @ T_camera_lidar`` (identity before
        the fit, or when the fit was rejected)."""
        ...

    @property
    def fit(self) -> ExtrinsicFit | None:
        """The fit, once made (accepted or not)."""
        ...

    def offer(
        self,
        points_camera: FloatArray,
        depth_m: npt.NDArray[np.floating],
        intrinsics: CameraIntrinsics,
    ) -> None:
        """One frame: its scan in the camera frame through the given extrinsic, (N, 3) [m],
        and its (H, W) depth image [m] (0 or NaN: no depth)."""
        ...


class NoRefinement:
    """The extrinsic as given."""

    wants_frames = False
    correction: FloatArray = IDENTITY
    fit: ExtrinsicFit | None = None

    def offer(
        self,
        points_camera: FloatArray,
        depth_m: npt.NDArray[np.floating],
        intrinsics: CameraIntrinsics,
    ) -> None:
        return None


class DepthRefinement:
    """Fit the correction once, on every ``every``-th of the first offered frames."""

    def __init__(self, params: ExtrinsicRefinementParams) -> None:
        self.params = params
        self._offered = 0
        self._kept = 0
        self._points: list[FloatArray] = []  # per kept frame: the returns that fall on depth
        #: the kept frames' depth [m] and depth edges, (frames, H, W), allocated once
        self._depths: npt.NDArray[np.float32] | None = None
        self._edges: npt.NDArray[np.bool_] | None = None
        self._intrinsics: CameraIntrinsics | None = None
        self.correction: FloatArray = IDENTITY
        self.fit: ExtrinsicFit | None = None
        self._lock = threading.Lock()  # ``process`` may be called from several threads
        #: the background fit (``params.background``), once started
        self.thread: threading.Thread | None = None

    @property
    def wants_frames(self) -> bool:
        return self.fit is None and self.thread is None

    def offer(
        self,
        points_camera: FloatArray,
        depth_m: npt.NDArray[np.floating],
        intrinsics: CameraIntrinsics,
    ) -> None:
        with self._lock:
            self._offer(points_camera, depth_m, intrinsics)

    def _offer(
        self,
        points_camera: FloatArray,
        depth_m: npt.NDArray[np.floating],
        intrinsics: CameraIntrinsics,
    ) -> None:
        if self.fit is not None or self.thread is not None:
            return
        k = self._offered
        self._offered += 1
        if k % self.params.every:
            return
        if self._depths is None:
            self._intrinsics = intrinsics
            shape = (self.params.frames, *np.shape(depth_m))
            self._depths = np.empty(shape, dtype=np.float32)
            self._edges = np.empty(shape, dtype=bool)
        elif depth_m.shape != self._depths.shape[1:] or intrinsics != self._intrinsics:
            return  # one camera model per sample (a resized stream: keep the first)
        assert self._edges is not None
        n = self._kept
        self._depths[n] = depth_m
        # each frame's edges when it comes (the median filter is most of the fit's cost);
        # a 3 x 3 median: a third of the 5 x 5's cost, and as good a fit on the simulator
        self._edges[n] = depth_edges(self._depths[n], smooth=3)
        one = LidarDepthSample(
            np.asarray(points_camera, dtype=np.float64),
            np.zeros(len(points_camera), dtype=np.int64),
            self._depths[n : n + 1],
            self._edges[n : n + 1],
            intrinsics,
        )
        self._points.append(one.points_camera[one.match().valid])
        self._kept += 1
        if self._kept >= self.params.frames:
            if self.params.background:
                # the sample is complete and nothing else writes it: the thread owns it
                self.thread = threading.Thread(
                    target=self._fit_in_background, name="artmap-extrinsic-fit", daemon=True
                )
                self.thread.start()
            else:
                self._fit()

    def _fit(self) -> None:
        p = self.params
        assert self._intrinsics is not None and self._depths is not None
        assert self._edges is not None
        counts = [len(x) for x in self._points]
        points = np.concatenate(self._points)
        index = np.repeat(np.arange(len(counts)), counts)
        used = LidarDepthSample(points, index, self._depths, self._edges, self._intrinsics)
        n = len(points)
        if n > p.max_points:  # an even stride: deterministic, and every frame keeps its share
            used = used.subset(np.arange(n) % math.ceil(n / p.max_points) == 0)
        fit = refine_extrinsic(used, max_angle_deg=p.max_angle_deg, max_shift_m=p.max_shift_m)
        self._points, self._depths, self._edges = [], None, None  # not needed after the fit
        gain = accepted_gain(fit)
        if gain >= p.min_gain:
            self.correction = fit.correction  # before ``fit``: a reader seeing it sees both
            log.info(
                "lidar-camera extrinsic refined on %d frames (%d returns on depth): "
                "%.2f deg, %.1f cm; depth residual %.4f -> %.4f (-%.0f %%)",
                len(counts), len(used.points_camera), math.degrees(fit.angle_rad),
                100 * fit.shift_m, fit.cost_before, fit.cost_after, 100 * gain,
            )  # fmt: skip
        else:
            log.info(
                "lidar-camera extrinsic kept as given: the best correction (%.2f deg, "
                "%.1f cm) lowers the depth residual by %.0f %% only (min_gain %.0f %%)",
                math.degrees(fit.angle_rad), 100 * fit.shift_m, 100 * gain, 100 * p.min_gain,
            )  # fmt: skip
        self.fit = fit

    def _fit_in_background(self) -> None:
        """:meth:`_fit` in its thread: a failure is one logged line, the extrinsic stays."""
        try:
            self._fit()
        except Exception as exc:  # a thread has no caller to raise to
            self._points, self._depths, self._edges = [], None, None  # nor the 47 MB
            log.warning("lidar-camera extrinsic not refined (the fit failed: %s)", exc)


def accepted_gain(fit: ExtrinsicFit) -> float:
    """The fraction of the depth residual a fit removes (0 for no usable points)."""
    if not (fit.cost_before > 0.0) or math.isnan(fit.cost_after):
        return 0.0
    return max(0.0, (fit.cost_before - fit.cost_after) / fit.cost_before)


def make_refiner(params: ExtrinsicRefinementParams, uses_both: bool) -> ExtrinsicRefiner:
    """The refiner for a mapper (``uses_both``: it reads depth and lidar)."""
    if params.enabled and uses_both:
        return DepthRefinement(params)
    return NoRefinement()
