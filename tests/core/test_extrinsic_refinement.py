"""The lidar-camera extrinsic refined on a run's own frames (artmap.core.extrinsic_refinement)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from artmap.config import load_config
from artmap.core.extrinsic_check import LidarDepthSample, depth_edges, refine_extrinsic, rigid
from artmap.core.extrinsic_refinement import (
    IDENTITY,
    DepthRefinement,
    NoRefinement,
    make_refiner,
)
from artmap.core.params import ExtrinsicRefinementParams, MapperParams
from artmap.core.pipeline import ArtifactsMapper
from artmap.core.types import Frame, SensorSetup
from artmap.errors import ConfigError

from .test_extrinsic_check import _corner_scene

PAPER = Path(__file__).parents[2] / "src" / "artmap" / "sim" / "configs" / "paper.yaml"

#: the lidar sits 1.5 deg about the camera's y axis (yaw) and 0.5 deg about x (pitch) off
#: the extrinsic the mapper is given
ERROR = rigid(np.array([math.radians(0.5), math.radians(1.5), 0.0, 0.0, 0.0, 0.0]))


def _rotation_deg(R: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, (np.trace(R[:3, :3]) - 1.0) / 2.0)))


def test_a_rotated_lidar_is_corrected_once_enough_frames_are_kept() -> None:
    depth, K, pts = _corner_scene()
    wrong = pts @ ERROR[:3, :3].T  # where the given extrinsic puts the true surface points
    r = DepthRefinement(ExtrinsicRefinementParams(frames=3, every=2))
    for _ in range(5):  # offers 0, 2 and 4 are kept; the fit comes with the fifth
        assert r.wants_frames and r.correction is IDENTITY
        r.offer(wrong, depth[0], K)
    assert not r.wants_frames and r.fit is not None
    # the correction undoes the error: C @ ERROR = I within the fit's 0.3 deg
    assert _rotation_deg(r.correction @ ERROR) < 0.3
    assert _rotation_deg(r.correction) == pytest.approx(_rotation_deg(ERROR), abs=0.3)
    assert r.fit.cost_after < 0.5 * r.fit.cost_before
    before = r.correction
    r.offer(pts, depth[0], K)  # after the fit nothing changes it
    assert r.correction is before


def test_a_right_extrinsic_is_kept_as_given() -> None:
    depth, K, pts = _corner_scene()
    r = DepthRefinement(ExtrinsicRefinementParams(frames=2, every=1))
    r.offer(pts, depth[0], K)
    r.offer(pts, depth[0], K)
    assert r.fit is not None and not r.wants_frames
    assert r.correction is IDENTITY  # no correction lowers the residual by 3 %


def test_frames_of_another_camera_model_are_not_mixed_into_the_sample() -> None:
    depth, K, pts = _corner_scene()
    r = DepthRefinement(ExtrinsicRefinementParams(frames=2, every=1))
    r.offer(pts, depth[0], K)
    r.offer(pts, depth[0][:, :100], replace(K, width=100))  # a resized stream: skipped
    assert r.wants_frames and r.fit is None
    r.offer(pts, depth[0], K)
    assert r.fit is not None


def test_disabled_or_without_both_sensors_it_does_nothing() -> None:
    on = ExtrinsicRefinementParams(enabled=True)
    assert ExtrinsicRefinementParams().enabled  # on by default since 2026-12-24
    assert isinstance(make_refiner(on, uses_both=True), DepthRefinement)
    assert isinstance(make_refiner(on, uses_both=False), NoRefinement)
    off = make_refiner(ExtrinsicRefinementParams(enabled=False), uses_both=True)
    assert isinstance(off, NoRefinement) and not off.wants_frames
    off.offer(np.zeros((3, 3)), np.zeros((4, 4)), None)  # type: ignore[arg-type]
    assert off.correction is IDENTITY and off.fit is None


def test_bad_values_are_one_config_error() -> None:
    with pytest.raises(ConfigError, match=r"extrinsic_refinement\.frames: must be in \[1, "):
        ExtrinsicRefinementParams(frames=0)
    with pytest.raises(ConfigError, match="min_gain"):
        ExtrinsicRefinementParams(min_gain=1.0)
    with pytest.raises(ConfigError, match="max_angle_deg"):
        ExtrinsicRefinementParams(max_angle_deg=-1.0)


def test_the_paper_config_keeps_the_extrinsic_as_given() -> None:
    assert not load_config(PAPER).to_params().lidar.extrinsic_refinement.enabled


def test_the_mapper_projects_the_scan_through_the_refined_extrinsic() -> None:
    depth, K, pts = _corner_scene()
    T_camera_lidar = np.eye(4)
    T_camera_lidar[:3, 3] = (0.0, -0.1, 0.0)  # the lidar 10 cm above the camera
    # the given extrinsic puts a return p_L at t + p_L; make that ERROR p for the true
    # surface point p (the lidar rotated about the camera, as in the first test)
    lidar = pts @ ERROR[:3, :3].T - T_camera_lidar[:3, 3]
    params = replace(
        MapperParams(sensors=SensorSetup.FUSION),
        lidar=replace(
            MapperParams().lidar,
            extrinsic_refinement=ExtrinsicRefinementParams(enabled=True, frames=2, every=1),
        ),
    )
    mapper = ArtifactsMapper(replace(params, manager=replace(params.manager, stabilizer="inline")))
    frames = [
        Frame(
            stamp=k,
            intrinsics=K,
            T_map_camera=np.eye(4),
            depth=depth[0],
            lidar_points=lidar,
            T_camera_lidar=T_camera_lidar,
        )
        for k in range(3)
    ]
    for f in frames[:2]:
        mapper.process(f, [])
    assert mapper.extrinsic.fit is not None and mapper.extrinsic.correction is not IDENTITY
    # through the corrected extrinsic the returns land back on the surface points
    C = mapper.extrinsic.correction
    moved = (lidar + T_camera_lidar[:3, 3]) @ C[:3, :3].T + C[:3, 3]
    assert np.median(np.linalg.norm(moved - pts, axis=1)) < 0.02
    assert np.median(np.linalg.norm(lidar + T_camera_lidar[:3, 3] - pts, axis=1)) > 0.05


def test_the_fit_equals_refine_extrinsic_on_the_stacked_frames() -> None:
    """Edges per frame as they come and only the returns on depth kept: the same fit as
    the definition (all kept frames stacked, :func:`refine_extrinsic` on their points)."""
    depth, K, pts = _corner_scene()
    frames = [depth[0], np.roll(depth[0], 7, axis=1)]  # two different views
    wrong = pts @ ERROR[:3, :3].T
    extra = np.array([[0.0, 0.0, -1.0], [50.0, 0.0, 1.0]])  # behind the camera, off the image
    r = DepthRefinement(ExtrinsicRefinementParams(frames=2, every=1, max_points=1000))
    for d in frames:
        r.offer(np.vstack([wrong, extra]), d, K)
    stack = np.stack(frames)
    both = np.vstack([wrong, extra])
    sample = LidarDepthSample(
        np.vstack([both, both]),
        np.repeat(np.arange(2), len(both)),
        stack,
        depth_edges(stack, smooth=3),
        K,
    )
    used = sample.subset(sample.match().valid)
    n = len(used.points_camera)
    used = used.subset(np.arange(n) % math.ceil(n / 1000) == 0)
    expected = refine_extrinsic(used, max_angle_deg=3.0, max_shift_m=0.05)
    assert r.fit is not None
    assert np.array_equal(r.fit.correction, expected.correction)
    assert r.fit.cost_after == expected.cost_after


def test_the_background_fit_gives_the_same_correction_without_blocking_the_caller() -> None:
    depth, K, pts = _corner_scene()
    wrong = pts @ ERROR[:3, :3].T
    inline, background = (
        DepthRefinement(ExtrinsicRefinementParams(frames=3, every=1, background=b))
        for b in (False, True)
    )
    for _ in range(3):
        inline.offer(wrong, depth[0], K)
        background.offer(wrong, depth[0], K)
    assert inline.thread is None and inline.fit is not None
    assert background.thread is not None and not background.wants_frames
    background.offer(wrong, depth[0], K)  # while (or after) it fits: ignored
    background.thread.join(timeout=60)
    assert not background.thread.is_alive() and background.fit is not None
    assert np.array_equal(background.correction, inline.correction)
    assert _rotation_deg(background.correction @ ERROR) < 0.3


def test_a_failing_background_fit_is_one_logged_line(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import artmap.core.extrinsic_refinement as er

    def broken(*a: object, **k: object) -> None:
        raise FloatingPointError("no points")

    monkeypatch.setattr(er, "refine_extrinsic", broken)
    depth, K, pts = _corner_scene()
    r = DepthRefinement(ExtrinsicRefinementParams(frames=1, every=1, background=True))
    with caplog.at_level("WARNING", logger="artmap.core.extrinsic_refinement"):
        r.offer(pts, depth[0], K)
        assert r.thread is not None
        r.thread.join(timeout=60)
    assert r.correction is IDENTITY and r.fit is None and not r.wants_frames
    assert r._depths is None and r._edges is None and r._points == []  # buffers given back
    assert [m for m in caplog.messages if "not refined" in m] == [
        "lidar-camera extrinsic not refined (the fit failed: no points)"
    ]
