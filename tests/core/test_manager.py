"""Artifacts manager (Section III-B): Eq. (7)-(8), the stabilizer, expiry, the final merge, threads."""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.manager import ArtifactsManager
from artmap.core.params import ManagerParams
from artmap.core.tracks import ArtifactTrack

from ._observations import cobs, obs


def inline(**kw: object) -> ManagerParams:
    return ManagerParams(stabilizer="inline", **kw)  # type: ignore[arg-type]


def test_promoted_only_after_half_the_window_of_consistent_observations() -> None:
    m = ArtifactsManager(inline(window=10))
    for i in range(4):
        m.update([obs(2.0 + 0.01 * i, t=i * 0.2)])
        m.stabilize()
    assert m.stable_artifacts() == [] and len(m.temporary_artifacts()) == 1
    m.update([obs(2.0, t=1.0)])  # 5 = N/2 observations
    assert m.stabilize() == 1
    stable = m.stable_artifacts()
    assert len(stable) == 1 and stable[0].observations == 5 and m.temporary_artifacts() == []


def noisy_stream(n: int) -> list[float]:
    """x = 0, +0.35, -0.35, +0.35, ...: each within rho = 0.6 of the running mean, so all associate."""
    return [0.0] + [0.35 * (-1) ** i for i in range(n - 1)]


def test_noisy_stream_is_not_promoted(rng: np.random.Generator) -> None:
    # window {0, +-0.35 x 9}: mean 0.035, sigma = 0.109 m^2, rms 0.33 m > rho / 2 = 0.3 m
    m = ArtifactsManager(inline(window=10))
    for i, x in enumerate(noisy_stream(100)):
        m.update([obs(x, r=0.6, t=0.1 * i)])
        m.stabilize()
    assert m.stable_artifacts() == [] and m.stats.associated == 99
    (a,) = m.temporary_artifacts()
    assert math.sqrt(a.variance) > 0.3
    # the same object observed consistently (2 cm noise): promoted exactly when N/2 = 5 are in
    m = ArtifactsManager(inline(window=10))
    for i, p in enumerate(rng.normal(0.0, 0.02, (5, 3))):
        assert m.stable_artifacts() == []
        m.update([obs(*p, r=0.4, t=0.1 * i)])
        m.stabilize()
    assert len(m.stable_artifacts()) == 1


def test_paper_stability_compares_sigma_in_square_metres() -> None:
    # Eq. (8) literally: sigma = 0.109 m^2 < rho / 2 = 0.3 -> stable in "paper" mode,
    # while the rms test (0.33 m > 0.3 m) rejects the same window.
    for stability, expected in (("paper", 1), ("rms", 0)):
        m = ArtifactsManager(inline(window=10, stability=stability))
        m.update([obs(x, r=0.6, t=0.1 * i) for i, x in enumerate(noisy_stream(10))])
        m.stabilize()
        assert len(m.stable_artifacts()) == expected, stability
        assert m.stats.associated == 9


def test_stable_artifact_is_updated_not_duplicated() -> None:
    m = ArtifactsManager(inline(window=6))
    m.update([obs(1.0, t=0.1 * i) for i in range(6)])
    m.stabilize()
    (a,) = m.stable_artifacts()
    m.update([obs(1.1, t=1.0 + 0.1 * i) for i in range(6)])
    m.stabilize()
    (b,) = m.stable_artifacts()
    assert b.id == a.id and b.observations == 12 and m.temporary_artifacts() == []
    assert b.position[0] == pytest.approx(1.1)  # the window now holds the 6 newer ones


def test_classes_never_associate() -> None:
    m = ArtifactsManager(inline())
    ids = m.update([obs(1.0, cls="chair"), obs(1.0, cls="person"), obs(1.05, cls="chair")])
    assert ids[0] == ids[2] != ids[1]


def test_association_radius_floor_and_cap() -> None:
    p = inline(min_association_radius=0.25, max_association_radius=1.0)
    m = ArtifactsManager(p)
    a = m.update([obs(0.0, r=0.01)])[0]
    assert m.update([obs(0.2, r=0.01)])[0] == a  # tiny radius: the 0.25 m floor applies
    b = m.update([obs(5.0, r=5.0)])[0]
    assert m.update([obs(6.2, r=5.0)])[0] != b  # huge radius: capped at 1 m


def test_temporary_artifacts_expire_stable_ones_stay() -> None:
    m = ArtifactsManager(inline(window=4, temporary_timeout=10.0))
    m.update([obs(0.0, t=0.0)])  # seen once: stays temporary
    m.update([obs(5.0, t=0.1 * i) for i in range(4)])  # becomes stable
    m.stabilize()
    assert len(m.temporary_artifacts()) == 1 and len(m.stable_artifacts()) == 1
    m.update([obs(20.0, t=9.0)])
    m.stabilize()
    assert len(m.temporary_artifacts()) == 2  # 9 s < 10 s timeout
    m.update([obs(30.0, t=10.5)])  # data time 10.5 s: the artifact last seen at 0 s is 10.5 s old
    m.stabilize()
    temp = m.temporary_artifacts()
    assert sorted(a.position[0] for a in temp) == [20.0, 30.0]
    assert len(m.stable_artifacts()) == 1 and m.stats.expired == 1
    # the expired artifact is gone from the index too: a new observation there starts afresh
    new_id = m.update([obs(0.0, t=11.0)])[0]
    assert new_id not in {a.id for a in m.stable_artifacts()}


def test_manager_merge_updates_buffers() -> None:
    m = ArtifactsManager(inline(window=4, max_association_radius=0.3))
    m.update([obs(0.0, r=0.5, t=0.1 * i) for i in range(4)])
    # 0.45 > 0.3 cap: second artifact (observed in other frames: not side by side)
    m.update([obs(0.45, r=0.5, t=1.0 + 0.1 * i) for i in range(4)])
    m.stabilize()
    assert len(m.stable_artifacts()) == 2
    assert m.merge_overlapping() == 1
    (a,) = m.stable_artifacts()
    assert a.position[0] == pytest.approx(0.225) and a.observations == 8


@settings(max_examples=40, deadline=None)
@given(
    positions=st.lists(
        st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0, 2)), min_size=1, max_size=60
    ),
    query=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0, 2)),
    radius=st.floats(0.1, 2.0),
)
def test_spatial_index_finds_the_same_artifact_as_brute_force(positions, query, radius) -> None:  # type: ignore[no-untyped-def]
    p = inline(min_association_radius=0.1, max_association_radius=1.5, use_observation_radius=False)
    m = ArtifactsManager(p)
    tracks = []
    for i, (x, y, z) in enumerate(positions):
        t = ArtifactTrack(i + 1, obs(x, y, z, r=radius), window=4)
        m._index.insert(t)
        tracks.append(t)
    o = obs(*query, r=radius)
    found = m._associate(o)
    r = min(max(radius, 0.1), 1.5)
    d = [math.dist(t.mean, query) for t in tracks]
    inside = [k for k, dk in enumerate(d) if dk < r]
    if not inside:
        assert found is None
    else:
        best = min(inside, key=lambda k: d[k])
        assert found is not None and math.isclose(math.dist(found.mean, query), d[best])


def test_concurrent_updates_while_the_stabilizer_thread_runs() -> None:
    m = ArtifactsManager(
        ManagerParams(window=4, stabilizer="thread", stabilizer_period=0.001, temporary_timeout=0.5)
    )
    m.start()
    assert m.running
    errors: list[BaseException] = []
    n_threads, n_obs = 4, 1500

    def worker(k: int) -> None:
        try:
            rng = np.random.default_rng(k)
            for i in range(n_obs):
                c = rng.integers(0, 40)
                m.update([obs(float(c), float(k), r=0.4, t=i * 0.001, cls=f"c{c % 3}")])
                if i % 50 == 0:
                    m.stable_artifacts()
                    m.temporary_artifacts()
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    m.stop()
    assert not errors and not m.running
    assert m.stats.observations == n_threads * n_obs == m.stats.created + m.stats.associated
    stable, temp = m.stable_artifacts(), m.temporary_artifacts()
    ids = [a.id for a in stable] + [a.id for a in temp]
    assert len(ids) == len(set(ids))  # never in both buffers
    assert m.stats.created == len(ids) + m.stats.expired
    observed = sum(a.observations for a in stable) + sum(a.observations for a in temp)
    assert observed <= m.stats.observations
    assert len(stable) > 0 and m.stats.stabilized == len(stable)


def test_partial_views_update_but_never_create() -> None:
    from dataclasses import replace

    m = ArtifactsManager(inline(window=4))
    part = replace(obs(1.0), partial=True)
    assert m.update([part]) == [-1] and len(m) == 0 and m.stats.partial_skipped == 1
    (a,) = m.update([obs(1.0)])
    assert m.update([replace(obs(1.1), partial=True)]) == [a]  # updates the artifact it matches
    assert m.temporary_artifacts()[0].observations == 2


def test_manager_merges_one_object_labelled_two_ways_by_majority() -> None:
    m = ArtifactsManager(inline(window=4))
    # a plant seen 6 times, labelled "vase" in 3 other frames, 5 cm away
    m.update([obs(0.0, r=0.3, cls="plant", t=0.2 * i) for i in range(6)])
    m.update([obs(0.05, r=0.3, cls="vase", t=0.1 + 0.2 * i) for i in range(3)])
    # a real vase beside a person, both detected in every frame: kept apart
    m.update([obs(5.0, r=0.3, cls="person", t=3.0 + 0.2 * i) for i in range(4)])
    m.update([obs(5.1, r=0.2, cls="vase", t=3.0 + 0.2 * i) for i in range(4)])
    m.stabilize()
    assert len(m.stable_artifacts()) == 4
    assert m.merge_overlapping(1.5) == 1
    arts = sorted(m.stable_artifacts(), key=lambda a: a.position[0])
    assert [a.class_name for a in arts] == ["plant", "person", "vase"]
    # weighted: x = (6 * 0 + 3 * 0.05) / 9
    assert arts[0].position[0] == pytest.approx(0.15 / 9) and arts[0].observations == 9


def test_paper_merge_has_no_class_vote() -> None:
    m = ArtifactsManager(inline(window=4, merge_classes=False))
    m.update([obs(0.0, r=0.3, cls="plant", t=0.2 * i) for i in range(4)])
    m.update([obs(0.05, r=0.3, cls="vase", t=0.1 + 0.2 * i) for i in range(4)])
    m.stabilize()
    assert m.merge_overlapping() == 0 and len(m.stable_artifacts()) == 2


def test_association_gates_with_the_mean_radius() -> None:
    # a couch track with views of radius 0.3 and one of 1.4: its max radius would be 1.4,
    # but an observation 1.0 m away is only associated within the mean (0.41) -> a new track
    m = ArtifactsManager(inline(window=10, radius_statistic="max", use_observation_radius=False))
    (a,) = set(
        m.update([obs(0.0, r=r, cls="couch", t=0.2 * i) for i, r in enumerate([0.3] * 9 + [1.4])])
    )
    (b,) = m.update([obs(1.0, r=0.3, cls="couch", t=5.0)])
    assert b != a
    (c,) = m.update([obs(0.3, r=0.3, cls="couch", t=5.2)])
    assert c == a  # 0.3 m < 0.41 m


def _long_run(cap: int | None, monkeypatch: pytest.MonkeyPatch) -> list:
    """2000 frames at 10 Hz: two persons side by side (seen together in every frame), and a
    plant the segmenter calls a vase in every third frame (never both in one frame)."""
    import artmap.core.tracks as tracks

    monkeypatch.setattr(tracks, "COVISIBILITY_STAMPS", cap)
    m = ArtifactsManager(inline(window=10))
    rng = np.random.default_rng(0)
    for k in range(2000):
        t = 0.1 * k
        jitter = rng.normal(0.0, 0.01, 3)
        batch = [obs(0.0 + jitter[0], r=0.3, cls="person", t=t),
                 obs(0.45 + jitter[1], r=0.3, cls="person", t=t),
                 obs(4.0 + jitter[2], r=0.3, cls="vase" if k % 3 == 0 else "plant", t=t)]  # fmt: skip
        m.update(batch)
        if k % 10 == 9:
            m.stabilize()
    m.merge_overlapping(1.5)
    tracks = sorted(m._stable.values(), key=lambda a: a.id)  # type: ignore[attr-defined]
    assert max(len(a.stamps) for a in tracks) <= (2 * cap if cap else 2000)
    return [a.snapshot() for a in tracks]


def test_capped_stamps_give_the_same_final_merge(monkeypatch: pytest.MonkeyPatch) -> None:
    every = _long_run(None, monkeypatch)
    capped = _long_run(512, monkeypatch)
    # the persons stay two (co-visible), the plant absorbs its vase labels: 3 artifacts
    assert [a.class_name for a in every] == ["person", "person", "plant"]
    assert len(capped) == len(every)
    for a, b in zip(every, capped, strict=True):
        assert (a.id, a.class_name, a.observations) == (b.id, b.class_name, b.observations)
        assert np.array_equal(a.position, b.position) and a.radius == b.radius


# --------------------------------------------------------------------------- covariances


def test_standard_error_rule_makes_a_scattered_far_object_stable() -> None:
    # ten views 20 m away scattering +-0.4 m across the ray (pose noise), each with that
    # variance: RMS spread 0.4 > rho / 2 = 0.15 (the RMS rule refuses), standard error
    # on the floor plan sqrt(0.16 / 10) = 0.126 < 0.5 rho and s = 1/3: stable
    p = inline(stable_min_support=8)
    track = ArtifactTrack(1, cobs(20.0, 0.4, cov=(0.01, 0.16, 0.01)), 10, information=True)
    for k in range(1, 10):
        track.add(cobs(20.0, 0.4 if k % 2 == 0 else -0.4, cov=(0.01, 0.16, 0.01)))
    assert math.sqrt(track.variance) == pytest.approx(0.4)
    assert track.consistency == pytest.approx(1 / 3)
    assert track.is_stable(p)
    assert not track.is_stable(inline(stable_min_support=11))  # not enough support
    # the same scatter claimed 20x more precise: the spread is not explained (s = 20 / 3)
    tight = ArtifactTrack(1, cobs(20.0, 0.4, cov=(0.01, 0.008, 0.01)), 10, information=True)
    for k in range(1, 10):
        tight.add(cobs(20.0, 0.4 if k % 2 == 0 else -0.4, cov=(0.01, 0.008, 0.01)))
    assert tight.consistency == pytest.approx(20 / 3)
    assert not tight.is_stable(p)


def _views(distances: list[float], spread: float = 0.2) -> ArtifactTrack:
    """A track of views alternating +-spread across the ray (map y), each with that variance,
    from the given distances [m]."""
    cov = (0.01, spread**2, 0.01)
    track = ArtifactTrack(1, replace(cobs(20.0, spread, cov=cov), distance=distances[0]), 10,
                          information=True)  # fmt: skip
    for k, d in enumerate(distances[1:], start=1):
        y = spread if k % 2 == 0 else -spread
        track.add(replace(cobs(20.0, y, cov=cov), distance=d))
    return track


def test_a_track_only_seen_far_needs_less_support() -> None:
    # six views +-0.2 m: RMS spread 0.2 > rho / 2 = 0.15 (the RMS rule refuses); standard
    # error sqrt(0.04 / 6) = 0.082 < 0.5 rho = 0.15, s = 1/3: only the support decides
    p = inline(stable_min_support=8, stable_min_support_far=5, far_support_range=12.0)
    far = _views([20.0, 18.5, 21.0, 19.0, 22.0, 20.0])
    assert math.sqrt(far.variance) == pytest.approx(0.2)
    assert far.consistency == pytest.approx(1 / 3)
    assert far.min_distance == 18.5
    assert far.is_stable(p)  # 6 >= 5, never seen from nearer than 12 m
    assert not far.is_stable(inline(stable_min_support=8, stable_min_support_far=8))
    # the same scatter seen from 3 m needs the full support (8): near views are many
    assert not _views([3.0] * 6).is_stable(p)
    # one view from 11.9 m makes it a near track, once and for all
    assert not _views([20.0, 18.5, 11.9, 19.0, 22.0, 20.0]).is_stable(p)
    assert _views([3.0] * 8).is_stable(p)
    # four far views: below the far support too
    assert not _views([20.0] * 4).is_stable(p)


def test_mahalanobis_gate_widens_with_the_observation_covariance() -> None:
    m = ArtifactsManager(inline())
    m.update([cobs(10.0, cov=(0.0025, 0.0025, 0.0025))])  # sigma 5 cm: a near view's
    # 0.6 m away: beyond the radius gate (max(0.3, 0.3)) and, at sigma 5 cm + the track's
    # 5 cm, d^2 = 0.36 / 0.005 = 72 > 11.34: a new track
    m.update([cobs(10.6, cov=(0.0025, 0.0025, 0.0025))])
    assert len(m) == 2
    m2 = ArtifactsManager(inline())
    m2.update([cobs(10.0, cov=(0.04, 0.04, 0.04))])
    # a far view, sigma 0.2 m each: d^2 = 0.36 / 0.08 = 4.5 <= 11.34: the same track
    m2.update([cobs(10.6, cov=(0.04, 0.04, 0.04))])
    assert len(m2) == 1
    # never beyond max_association_radius (1.5 m), however uncertain
    m2.update([cobs(12.0, cov=(4.0, 4.0, 4.0))])
    assert len(m2) == 2


def test_far_object_seen_twenty_times_with_pose_scatter_is_one_stable_artifact() -> None:
    # a person 20 m away seen 20 times while 1 deg / 0.5 deg pose noise scatters the views
    # by 0.4 m: the covariance model gives each view about that much across the ray
    from artmap.core.params import UncertaintyParams
    from artmap.core.uncertainty import camera_covariance, pose_covariance

    rng = np.random.default_rng(3)
    u = UncertaintyParams()
    m = ArtifactsManager(inline())
    truth = np.array([20.0, 0.0, 0.9])
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # optical -> map
    for k in range(20):
        p = truth + rng.normal(0.0, 1.0, 3) * np.array([0.15, 0.4, 0.1])
        cov = (
            R @ camera_covariance(R.T @ p, None, 400.0, u) @ R.T
            + pose_covariance(p, np.eye(4), u)
            + np.eye(3) * (u.shape_fraction * 0.3) ** 2
        )
        o = replace(obs(p[0], p[1], p[2], cls="person", r=0.3, t=0.2 * k), covariance=cov)
        m.update([o])
        m.stabilize()
    assert len(m) == 1
    (art,) = m.stable_artifacts()
    assert np.linalg.norm(art.position[:2] - truth[:2]) < 0.3
    # the paper's radius gate splits the same views into several tracks, none stable
    old = ArtifactsManager(inline(association="radius", track_mean="moving_average"))
    rng = np.random.default_rng(3)
    for k in range(20):
        p = truth + rng.normal(0.0, 1.0, 3) * np.array([0.15, 0.4, 0.1])
        old.update([obs(p[0], p[1], p[2], cls="person", r=0.3, t=0.2 * k)])
        old.stabilize()
    assert len(old) > 1


def test_two_persons_seventy_centimetres_apart_stay_two_and_nothing_grows_between() -> None:
    # two persons 0.7 m apart 3 m in front of the robot, each view sigma about 6 cm
    # (camera at 3 m + 1 deg pose + shape); every fourth frame the segmenter merged both
    # into one mask whose centroid lies half way, with the larger radius of the union
    rng = np.random.default_rng(1)
    m = ArtifactsManager(inline())
    a, b = np.array([3.0, -0.35, 0.9]), np.array([3.0, 0.35, 0.9])
    cov = (0.004, 0.004, 0.004)
    for k in range(40):
        t = 0.2 * k
        views = [a + rng.normal(0, 0.05, 3), b + rng.normal(0, 0.05, 3)]
        if k % 4 == 3:
            mid = 0.5 * (a + b) + rng.normal(0, 0.05, 3)
            m.update([replace(obs(*mid, cls="person", r=0.6, t=t), covariance=np.diag([0.02] * 3))])
        else:
            m.update([cobs(v[0], v[1], cov=cov, t=t) for v in views])
        m.stabilize()
    m.merge_overlapping(1.75)
    arts = m.stable_artifacts()
    assert len(arts) == 2
    ys = sorted(float(x.position[1]) for x in arts)
    assert ys[0] == pytest.approx(-0.35, abs=0.12) and ys[1] == pytest.approx(0.35, abs=0.12)
    assert not m.temporary_artifacts()  # the in-between views made no track of their own


def test_standard_error_rule_ignores_the_height_scatter_of_far_scan_rings() -> None:
    # ten lidar views of a far person: +-0.05 m on the floor plan, +-0.3 m in height (which
    # rings hit it), rho 0.1 (a sliver). Floor-plan standard error sqrt(0.0025 / 10) = 0.016
    # < 0.5 max(0.1, 0.25): stable; the 3-D RMS rule (0.30 > 0.05) would refuse
    track = ArtifactTrack(1, cobs(20.0, 0.05, cov=(1.0, 0.1, 0.2), r=0.1), 10, information=True)
    for k in range(1, 10):
        y, z = (0.05, 0.8) if k % 2 == 0 else (-0.05, 0.2)
        track.add(
            replace(cobs(20.0, y, cov=(1.0, 0.1, 0.2), r=0.1), position=np.array([20.0, y, z]))
        )
    assert track.horizontal_variance == pytest.approx(0.0025)
    assert track.is_stable(inline())
