"""Artifact tracks (Section III-B): Eq. (7)-(8), the radius statistics, the precision-weighted
mean, the co-visibility stamps."""

from __future__ import annotations

import pytest

from artmap.core.tracks import ArtifactTrack

from ._observations import S, cobs, obs, seen_at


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


def test_upper_quartile_radius_ignores_one_noisy_view() -> None:
    # ten views: radii 0.30 .. 0.48 plus one noisy 1.50; sorted index (3 * 9) // 4 = 6 -> 0.42
    radii = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40, 0.42, 0.44, 0.46, 1.50]
    t = ArtifactTrack(1, obs(0.0, r=radii[0]), window=10, radius_statistic="upper_quartile")
    for r in radii[1:]:
        t.add(obs(0.0, r=r))
    assert t.radius == pytest.approx(0.42)
    assert t.mean_radius == pytest.approx(sum(radii) / 10)  # 0.492: the association gate


def test_information_mean_and_standard_error_by_hand() -> None:
    # covariances 0.01 I and 0.04 I: weights 3 / 0.03 = 100 and 3 / 0.12 = 25,
    # mean (100 * 0 + 25 * 1) / 125 = 0.2
    track = ArtifactTrack(1, cobs(0.0, cov=(0.01, 0.01, 0.01)), window=10, information=True)
    track.add(cobs(1.0, cov=(0.04, 0.04, 0.04)))
    assert track.mean[0] == pytest.approx(0.2)
    # residuals 0.2 and 0.8: s = (0.04 / 0.01 + 0.64 / 0.04) / (3 * 2) = 20 / 6
    assert track.consistency == pytest.approx(20 / 6)
    # standard error (100^2 0.01 + 25^2 0.04) / 125^2 = 0.008 per axis, times s
    assert track.cov_mean is not None
    xx, xy, _, yy, _, zz = track.cov_mean
    assert xx == pytest.approx(0.008 * 20 / 6) and xy == 0.0
    assert yy == pytest.approx(0.008 * 20 / 6) and zz == pytest.approx(0.008 * 20 / 6)


def test_all_views_position_keeps_the_close_views_the_window_forgot() -> None:
    # views at x = 0 and 2 with variance 0.01 per axis (w = 3 / 0.03 = 100) and one at
    # x = 1 with 0.04 (w = 3 / 0.12 = 25); a window of 2 holds the last two:
    # window mean (25 * 1 + 100 * 2) / 125 = 1.8, all views (0 + 25 + 200) / 225 = 1.0
    views = [(0.0, 0.01), (1.0, 0.04), (2.0, 0.01)]
    tracks = [
        ArtifactTrack(1, cobs(0.0, cov=(0.01,) * 3), window=2, information=True, all_views=a)
        for a in (False, True)
    ]
    for t in tracks:
        for x, v in views[1:]:
            t.add(cobs(x, cov=(v,) * 3))
    window, every = tracks
    assert window.mean[0] == pytest.approx(1.8) and every.mean[0] == pytest.approx(1.8)
    assert window.snapshot().position[0] == pytest.approx(1.8)
    assert every.snapshot().position[0] == pytest.approx(1.0)
    assert every.cumulative == pytest.approx([225.0, 225.0, 0.0, 225 * 0.5])
    # a view without covariance: no weights for it, the window's moving average again
    every.add(obs(4.0))
    assert every.cumulative is None and every.position == every.mean


def test_all_views_positions_merge_by_their_weights() -> None:
    a = ArtifactTrack(1, cobs(0.0, cov=(0.01,) * 3), window=10, information=True, all_views=True)
    b = ArtifactTrack(2, cobs(0.3, cov=(0.04,) * 3), window=10, information=True, all_views=True)
    a.add(cobs(0.0, cov=(0.01,) * 3))  # weights: a 2 x 100, b 25
    from artmap.core.merge import merge_overlapping

    out, merges = merge_overlapping([a, b], 1.5)
    assert merges == 1
    assert out[0].position[0] == pytest.approx(25 * 0.3 / 225)  # 0.0333
    assert out[0].snapshot().position[0] == pytest.approx(0.3 / 9)


def test_covisibility_stamps_are_capped_to_the_newest(monkeypatch: pytest.MonkeyPatch) -> None:
    import artmap.core.merge as merge
    import artmap.core.tracks as tracks

    monkeypatch.setattr(tracks, "COVISIBILITY_STAMPS", 4)
    t = seen_at(1, 0.0, [float(k) for k in range(12)])
    # 9 stamps (> 2 * 4) at t=8 keep the newest 4 (5..8); then 9, 10, 11 are added
    assert t.stamps == {k * S for k in range(5, 12)}
    assert t.n_obs == 12  # the filter and the counts see every observation
    other = seen_at(2, 0.1, [float(k) for k in range(20, 26)])
    merge._absorb(t, other)  # 7 + 6 = 13 stamps > 8: the newest 4 stay
    assert t.stamps == {k * S for k in range(22, 26)}


def test_nothing_in_a_track_grows_with_its_observations(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every per-observation state of a track is capped: the windows (positions, radii for the
    radius statistic, view angles, covariance weights) at N, the stamps at 2 x the cap, the
    sensor counts at one key per sensor; the results are those of the last N views."""
    import artmap.core.tracks as tracks

    monkeypatch.setattr(tracks, "COVISIBILITY_STAMPS", 16)
    t = ArtifactTrack(1, cobs(0.0, r=0.3, t=0.0), window=4, radius_statistic="upper_quartile",
                      information=True)  # fmt: skip
    radii = [0.3 + 0.01 * (k % 7) for k in range(3000)]
    for k in range(1, 3000):
        t.add(cobs(0.001 * k, r=radii[k], t=0.1 * k))
    assert len(t.window) == 4 and t.info_window is not None and len(t.info_window) == 4
    assert len(t.stamps) <= 32 and len(t.sensor_counts) <= 2 and t.n_obs == 3000
    last = sorted(radii[-4:])
    assert t.radius == last[(3 * 3) // 4]  # the upper quartile of the last 4 radii
    assert t.mean[0] == pytest.approx(0.001 * (2996 + 2997 + 2998 + 2999) / 4)
