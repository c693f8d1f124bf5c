"""Via-point extraction from recordings (armtraj.analysis.extract) on synthetic ground truth."""

import numpy as np
import pytest

import armtraj
from armtraj import InputError
from armtraj.analysis.extract import extract_via_points, segment_recording
from armtraj.analysis.recordings import hand_kinematics

VIAS = [(0.0, 0.45), (0.12, 0.30), (0.18, 0.40)]
TIMES = [0.3, 0.6, 0.9]
T = 1.2


@pytest.fixture(scope="module")
def recording():
    r = armtraj.solve_via("ctc", (-0.15, 0.35), (0.20, 0.42), T, VIAS, via_times=TIMES, viscosity="table")
    t = np.arange(0.0, T + 1e-9, 0.01)
    return t, r.trajectory.hand(t)


@pytest.fixture(scope="module")
def aj_reach():
    """An angle-jerk reach of 0.8 s with 0.3 s of rest before and after, at 100 Hz, its clock starting at 12 s."""
    r = armtraj.solve("aj", (-0.15, 0.35), (0.20, 0.42), 0.8)
    t = np.arange(0.0, 1.4 + 1e-9, 0.01)
    xy = r.trajectory.hand(np.clip(t - 0.3, 0.0, 0.8))
    return 12.0 + t, xy


def test_known_via_points_are_extracted_back(recording):
    t, xy = recording
    ex = extract_via_points(t, xy, 1e-3, viscosity="table", segment="none")
    assert ex.within_tolerance and ex.max_error <= 1e-3
    assert ex.count <= len(VIAS)
    assert ex.count == len(VIAS)  # fewer cannot pass through all three
    np.testing.assert_allclose(ex.via_times, TIMES, atol=3 * 0.01)  # within a few samples
    assert ex.result.converged
    np.testing.assert_allclose(ex.hand, xy, atol=1e-3)
    # nothing filtered: the recording as given is the signal the tolerance was checked on
    assert ex.recorded_max_error == ex.max_error and ex.cutoff is None and (ex.onset_s, ex.offset_s) == (0.0, T)


def test_rms_metric_and_greedy_only(recording):
    t, xy = recording
    ex = extract_via_points(t, xy, 5e-4, viscosity="table", metric="rms", refine=False, segment="none")
    assert ex.rms_error <= 5e-4 and ex.metric == "rms"
    assert ex.count >= 1
    d = ex.to_dict()
    for key in (
        "count",
        "via",
        "max_error",
        "rms_error",
        "tolerance",
        "t",
        "hand",
        "onset_s",
        "offset_s",
        "recorded_max_error",
        "recorded_rms_error",
        "filtered",
        "recorded_t",
        "recorded",
    ):
        assert key in d
    assert len(d["via"]) == ex.count and set(d["via"][0]) == {"t", "x", "y"}


def test_a_loose_tolerance_needs_no_via_point():
    r = armtraj.solve("aj", (-0.15, 0.35), (0.20, 0.42), 0.8)
    t = np.linspace(0, 0.8, 81)
    ex = extract_via_points(t, r.trajectory.hand(t), 1e-4, criterion="aj", segment="none")
    assert ex.count == 0 and ex.max_error < 1e-9


def test_times_are_in_the_recordings_clock(aj_reach):
    t, xy = aj_reach
    ex = extract_via_points(t, xy, 1e-3, criterion="aj", refine=False)
    later = extract_via_points(t + 100.0, xy, 1e-3, criterion="aj", refine=False)
    # the 5 % rule on the filtered speed, found independently
    kin = hand_kinematics(t, xy, 10.0)
    above = np.flatnonzero(kin.speed >= 0.05 * kin.speed.max())
    assert ex.onset_s == pytest.approx(t[above[0]]) and ex.offset_s == pytest.approx(t[above[-1]])
    assert 12.3 < ex.onset_s < 12.4 and 13.0 < ex.offset_s < 13.1  # the movement runs 12.3 to 13.1 s
    assert ex.t[0] == ex.onset_s and ex.t[-1] == ex.offset_s
    assert ex.count >= 1
    assert np.all((ex.via_times > ex.onset_s) & (ex.via_times < ex.offset_s))
    np.testing.assert_array_equal(ex.via_times, ex.t[ex.via_index])
    # the same answer 100 s later in the clock: only the times move
    assert later.count == ex.count
    np.testing.assert_allclose(later.via_times, ex.via_times + 100.0, rtol=0, atol=1e-9)
    assert later.onset_s == pytest.approx(ex.onset_s + 100.0)
    assert later.max_error == pytest.approx(ex.max_error, rel=1e-9)


def test_errors_against_the_recording_as_given_and_against_the_filtered_signal(aj_reach):
    t, xy = aj_reach
    noisy = xy + np.random.default_rng(0).normal(0.0, 0.5e-3, xy.shape)
    ex = extract_via_points(t, noisy, 2e-3, criterion="aj", boundary="measured")
    assert ex.within_tolerance and ex.max_error <= 2e-3
    # the recording's own samples from onset to offset, and the regenerated path at those instants
    keep = (t >= ex.onset_s - 1e-12) & (t <= ex.offset_s + 1e-12)
    np.testing.assert_array_equal(ex.recorded_t, t[keep])
    np.testing.assert_array_equal(ex.recorded, noisy[keep])
    hand = ex.result.trajectory.hand(ex.recorded_t - ex.onset_s)
    d = np.linalg.norm(noisy[keep] - hand, axis=1)
    assert ex.recorded_max_error == pytest.approx(d.max(), rel=1e-12)
    assert ex.recorded_rms_error == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-12)
    # the noise is in the recording, not in the filtered signal the tolerance was checked on
    assert ex.recorded_max_error > ex.max_error
    assert ex.recorded_rms_error > 0.3e-3
    d_f = np.linalg.norm(ex.filtered - ex.hand, axis=1)
    assert ex.max_error == pytest.approx(d_f.max(), rel=1e-12)


def test_measured_boundary_starts_with_the_measured_velocity():
    """A noise-free reach that starts already moving: cut at its first sample, regenerated from its state."""
    r = armtraj.solve("ctc", (-0.15, 0.35), (0.20, 0.42), 0.8)
    t = np.arange(0.0, 0.8 + 1e-9, 0.01)
    xy = r.trajectory.hand(t)
    seg = segment_recording(t, xy)
    assert not seg.moving_start and seg.t[0] > 0 and seg.peak_speed > 0.5
    rest = extract_via_points(t, xy, 2e-3, criterion="aj", refine=False)
    measured = extract_via_points(t, xy, 2e-3, criterion="aj", boundary="measured")
    assert measured.count < rest.count
    d = measured.result.trajectory.hand_derivatives([0.0, measured.result.duration], 2)  # (order, time, 2)
    np.testing.assert_allclose(d[1, 0], seg.v[0], atol=1e-9)  # m/s: starts as the recording moves
    np.testing.assert_allclose(d[2, 0], seg.a[0], atol=1e-6)  # m/s^2
    np.testing.assert_allclose(d[1, 1], seg.v[-1], atol=1e-9)  # and ends so
    assert np.linalg.norm(seg.v[0]) > 0.02  # which is not rest


@pytest.mark.parametrize(
    "t,xy,match",
    [
        (np.linspace(0, 1, 5), np.zeros((5, 2)) + 0.4, "too few"),
        (np.array([0, 0.1, 0.1] + list(np.linspace(0.2, 1, 20))), np.full((23, 2), 0.4), "not strictly increasing"),
        (np.linspace(0, 1, 23), np.vstack([np.full((22, 2), 0.4), [[np.nan, 0.4]]]), "NaN"),
        (np.linspace(0, 1, 30), np.full((30, 2), 0.4), "no movement"),
    ],
)
def test_bad_recordings(t, xy, match):
    with pytest.raises(InputError, match=match):
        extract_via_points(t, xy, 1e-3)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(tolerance=-1.0), "tolerance"),
        (dict(max_via=-1), "max_via: expected an integer >= 0, got -1"),
        (dict(max_via=2.5), "max_via"),
        (dict(min_gap=0), "min_gap"),
        (dict(cutoff=0.0), "cutoff: expected a positive"),
        (dict(cutoff=float("nan")), "cutoff"),
        (dict(boundary="moving"), "boundary: unknown value 'moving'"),
        (dict(segment="all"), "segment: unknown value"),
        (dict(progress=3), "progress"),
    ],
)
def test_bad_arguments(recording, kw, match):
    t, xy = recording
    kw = {"tolerance": 1e-3, **kw}
    with pytest.raises(InputError, match=match):
        extract_via_points(t, xy, **kw)


def test_progress_reports_every_search_regeneration(aj_reach):
    t, xy = aj_reach
    calls = []
    ex = extract_via_points(t, xy, 1e-3, criterion="aj", progress=lambda *a: calls.append(a))
    assert len(calls) == ex.solves - 1 == len(ex.history)  # the final, certified solve is not part of the search
    assert calls[0][0] == "start" and calls[0][1] == 0
    assert [c[2] for c in calls] == [h["max_error"] for h in ex.history]


def test_the_search_warm_starts_its_trials_and_finds_what_a_cold_search_finds(recording, monkeypatch):
    """Every trial after the first starts from the movement it changes, and the search's Gomi–Osu
    fixed point stops at SEARCH_VISCOSITY_TOL; the final regeneration is cold and certified. A
    search without either (cold trials, B to 1e-12) picks the same via points, so the result is
    the same to the bit, and its trials' errors agree to far below the tolerance."""
    from armtraj.analysis import extract as ex_module

    t, xy = recording
    calls = []
    real = ex_module.regenerate

    def spy(*a, cold=False, **kw):
        calls.append((kw.get("warm_start"), kw["options"]))
        if cold:
            kw["warm_start"] = None
        return real(*a, **kw)

    monkeypatch.setattr(ex_module, "regenerate", spy)
    warm = extract_via_points(t, xy, 1e-3, viscosity=None, segment="none")
    assert calls[0][0] is None and all(w is not None for w, _ in calls[1:-1]) and calls[-1][0] is None
    assert {o.viscosity_tol for _, o in calls[:-1]} == {ex_module.SEARCH_VISCOSITY_TOL}
    assert calls[-1][1].viscosity_tol == 1e-12 and calls[-1][1].certify
    assert warm.result.converged and warm.result.viscosity_iterations > 0  # the Gomi-Osu rule ran

    monkeypatch.setattr(ex_module, "regenerate", lambda *a, **kw: spy(*a, cold=True, **kw))
    monkeypatch.setattr(ex_module, "SEARCH_VISCOSITY_TOL", 1e-12)
    cold = extract_via_points(t, xy, 1e-3, viscosity=None, segment="none")
    np.testing.assert_array_equal(warm.via_index, cold.via_index)
    assert warm.solves == cold.solves and warm.max_error == cold.max_error
    np.testing.assert_array_equal(warm.hand, cold.hand)
    errors = [[h["max_error"] for h in e.history] for e in (warm, cold)]
    np.testing.assert_allclose(errors[0], errors[1], rtol=0, atol=5e-8)  # m, against a tolerance of 1e-3
