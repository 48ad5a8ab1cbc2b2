"""Artifacts manager (Section III-B): Eq. (7)-(8), the stabilizer, expiry, the final merge, threads."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.manager import ArtifactsManager, ArtifactTrack, merge_overlapping
from artmap.core.params import ManagerParams
from artmap.core.types import Observation, Sensor

S = 1_000_000_000  # ns per second


def obs(
    x: float, y: float = 0.0, z: float = 0.5, *, cls: str = "chair", r: float = 0.4, t: float = 0.0
) -> Observation:
    return Observation(
        class_name=cls,
        position=np.array([x, y, z]),
        radius=r,
        view_angle=0.0,
        sensors=frozenset({Sensor.CAMERA, Sensor.LIDAR}),
        distance=3.0,
        stamp=int(t * S),
    )


def inline(**kw: object) -> ManagerParams:
    return ManagerParams(stabilizer="inline", **kw)  # type: ignore[arg-type]


def test_moving_average_and_variance_eq7_eq8() -> None:
    track = ArtifactTrack(1, obs(0.0), window=4)
    for x in (1.0, 2.0, 3.0):
        track.add(obs(x))
    # mu = (0 + 1 + 2 + 3) / 4 = 1.5; sigma = (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25
    assert track.mean == pytest.approx((1.5, 0.0, 0.5))
    assert track.variance == pytest.approx(1.25)
    track.add(obs(4.0))  # the window slides: {1, 2, 3, 4}
    assert track.mean[0] == pytest.approx(2.5) and track.variance == pytest.approx(1.25)
    assert track.n_obs == 5 and track.filled == 4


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


def make_track(
    track_id: int, x: float, y: float, n: int, r: float = 0.5, cls: str = "couch"
) -> ArtifactTrack:
    t = ArtifactTrack(track_id, obs(x, y, r=r, cls=cls), window=max(n, 2))
    for _ in range(n - 1):
        t.add(obs(x, y, r=r, cls=cls))
    return t


def test_merge_overlapping_same_class_weighted_by_observations() -> None:
    a = make_track(1, 0.0, 0.0, n=3)
    b = make_track(2, 0.6, 0.0, n=1)  # XY distance 0.6 < 0.5 + 0.5
    c = make_track(3, 0.3, 0.0, n=2, cls="person")  # overlaps both, other class
    d = make_track(4, 3.0, 0.0, n=5)  # far away
    out, merges = merge_overlapping([a, b, c, d])
    assert merges == 1
    by_id = {t.id: t for t in out}
    assert set(by_id) == {1, 3, 4}
    # weighted by observation count: x = (3 * 0 + 1 * 0.6) / 4 = 0.15
    assert by_id[1].mean[0] == pytest.approx(0.15) and by_id[1].n_obs == 4
    assert by_id[3].mean[0] == pytest.approx(0.3)


def test_merge_uses_xy_overlap_only() -> None:
    low = make_track(1, 0.0, 0.0, n=2)
    high = make_track(2, 0.2, 0.0, n=2)
    high.mean = (0.2, 0.0, 2.5)  # stacked 2 m higher: still overlapping on the XY plane
    out, merges = merge_overlapping([low, high])
    assert merges == 1 and len(out) == 1


def test_merge_does_not_chain_a_row_into_one() -> None:
    # five couches 0.9 m apart with radius 0.5: neighbours overlap (0.9 < 1.0), but after the
    # closest pairs merge the merged centres are 1.8 m apart and stop overlapping
    row = [make_track(i + 1, 0.9 * i, 0.0, n=2) for i in range(5)]
    out, _ = merge_overlapping(row)
    assert len(out) >= 2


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


def seen_at(
    track_id: int, x: float, stamps: list[float], *, r: float = 0.45, cls: str = "couch"
) -> ArtifactTrack:
    """A track observed at x in the frames ``stamps`` [s]."""
    t = ArtifactTrack(
        track_id, obs(x, r=r, cls=cls, t=stamps[0]), window=10, radius_statistic="max"
    )
    for s in stamps[1:]:
        t.add(obs(x, r=r, cls=cls, t=s))
    return t


def test_max_radius_statistic_keeps_the_largest_view() -> None:
    # radii 0.2, 0.9, 0.4 (an end-on, a broadside and an oblique view of a couch)
    mean, largest = (
        ArtifactTrack(1, obs(0.0, r=0.2), window=10, radius_statistic=stat)
        for stat in ("mean", "max")
    )
    for r in (0.9, 0.4):
        mean.add(obs(0.0, r=r))
        largest.add(obs(0.0, r=r))
    assert mean.radius == pytest.approx(0.5)  # (0.2 + 0.9 + 0.4) / 3
    assert largest.radius == pytest.approx(0.9)
    # the window slides: once the 0.9 view leaves it, the largest is the next one
    for _ in range(9):
        largest.add(obs(0.0, r=0.3))
    assert largest.radius == pytest.approx(0.4)


def test_two_ends_of_a_couch_merge_with_the_generous_factor() -> None:
    # ends 1.2 m apart, radius 0.45 each: 1.2 > 0.9 (circles apart) but < 1.5 * 0.9 = 1.35
    near = seen_at(1, 0.0, [0.0, 0.2, 0.4])
    far = seen_at(2, 1.2, [30.0, 30.2])
    assert merge_overlapping([near, far], 1.0, True)[1] == 0
    out, merges = merge_overlapping([near, far], 1.5, True)
    assert merges == 1 and len(out) == 1
    # weighted by observations: (3 * 0 + 2 * 1.2) / 5 = 0.48
    assert out[0].mean[0] == pytest.approx(0.48) and out[0].n_obs == 5
    assert out[0].stamps == {int(s * S) for s in (0.0, 0.2, 0.4, 30.0, 30.2)}


def test_covisible_artifacts_are_never_merged() -> None:
    # two persons 0.5 m apart, radius 0.3: overlapping, but both detected in the frame at t=1
    a = seen_at(1, 0.0, [0.0, 1.0], r=0.3, cls="person")
    b = seen_at(2, 0.5, [1.0, 2.0], r=0.3, cls="person")
    out, merges = merge_overlapping([a, b], 1.5, True)
    assert merges == 0 and {t.id for t in out} == {1, 2}
    out, merges = merge_overlapping([a, b], 1.5, False)  # the paper's merge joins them
    assert merges == 1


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


def test_upper_quartile_radius_ignores_one_noisy_view() -> None:
    # ten views: radii 0.30 .. 0.48 plus one noisy 1.50; sorted index (3 * 9) // 4 = 6 -> 0.42
    radii = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40, 0.42, 0.44, 0.46, 1.50]
    t = ArtifactTrack(1, obs(0.0, r=radii[0]), window=10, radius_statistic="upper_quartile")
    for r in radii[1:]:
        t.add(obs(0.0, r=r))
    assert t.radius == pytest.approx(0.42)
    assert t.mean_radius == pytest.approx(sum(radii) / 10)  # 0.492: the association gate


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


def test_covisibility_stamps_are_capped_to_the_newest(monkeypatch: pytest.MonkeyPatch) -> None:
    import artmap.core.manager as manager

    monkeypatch.setattr(manager, "COVISIBILITY_STAMPS", 4)
    t = seen_at(1, 0.0, [float(k) for k in range(12)])
    # 9 stamps (> 2 * 4) at t=8 keep the newest 4 (5..8); then 9, 10, 11 are added
    assert t.stamps == {k * S for k in range(5, 12)}
    assert t.n_obs == 12  # the filter and the counts see every observation
    other = seen_at(2, 0.1, [float(k) for k in range(20, 26)])
    manager._absorb(t, other)  # 7 + 6 = 13 stamps > 8: the newest 4 stay
    assert t.stamps == {k * S for k in range(22, 26)}


def _long_run(cap: int | None, monkeypatch: pytest.MonkeyPatch) -> list:
    """2000 frames at 10 Hz: two persons side by side (seen together in every frame), and a
    plant the segmenter calls a vase in every third frame (never both in one frame)."""
    import artmap.core.manager as manager

    monkeypatch.setattr(manager, "COVISIBILITY_STAMPS", cap)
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
