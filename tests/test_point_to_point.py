"""SolveResult: sample fields made from the trajectory when first read, with the behaviour of stored arrays."""

import copy
import dataclasses
import pickle
import warnings

import numpy as np
import pytest

import armtraj
from armtraj._solvers.point_to_point import SAMPLE_FIELDS, LazySamples, SolveResult
from armtraj._trajectory import SpectralTrajectory

H_MOVE = dict(start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6, viscosity="table")


def _unmade(r) -> set:
    """The sample fields of r that are not arrays yet (read from the instance, past the descriptor)."""
    return {k for k in SAMPLE_FIELDS if isinstance(vars(r)[k], LazySamples)}


def _eager(r) -> SolveResult:
    """r rebuilt with every sample field given as an array (how results were built before)."""
    return dataclasses.replace(r, **{k: np.array(getattr(r, k)) for k in SAMPLE_FIELDS})


@pytest.fixture
def result():
    return armtraj.solve("ctc", samples=41, **H_MOVE)


def test_samples_are_made_when_first_read_and_then_kept(result):
    assert _unmade(result) == set(SAMPLE_FIELDS)
    assert result.t.shape == (41,) and _unmade(result) == set(SAMPLE_FIELDS) - {"t"}   # t needs no evaluation
    theta = result.theta
    assert _unmade(result) == {"hand", "speed", "torque"} and result.theta is theta
    t, th, hand, speed, torque = result.trajectory.samples(41, result.viscosity)
    np.testing.assert_array_equal(result.t, t)
    np.testing.assert_array_equal(theta, th)
    np.testing.assert_array_equal(result.hand, hand)
    np.testing.assert_array_equal(result.speed, speed)
    np.testing.assert_array_equal(result.torque, torque)
    assert not _unmade(result)
    # the samples are the trajectory's, with the result's own viscosity
    np.testing.assert_allclose(result.torque, result.trajectory.torque(result.t, B=result.viscosity), atol=1e-12)
    assert result.hand.shape == result.torque.shape == (41, 2) and result.speed.shape == (41,)


def test_a_lazy_result_is_dumped_and_shown_like_an_eager_one(result):
    eager = _eager(result)
    assert not _unmade(eager)
    lazy = armtraj.solve("ctc", samples=41, **H_MOVE)
    assert _unmade(lazy) == set(SAMPLE_FIELDS)
    assert repr(lazy) == repr(eager) and "41 samples" in repr(lazy)
    a, b = lazy.to_dict(), eager.to_dict()
    a.pop("solve_time_s"), b.pop("solve_time_s")
    assert a == b
    lazy2 = armtraj.solve("ctc", samples=41, **H_MOVE)
    df_lazy, df_eager = lazy2.to_dataframe(), eager.to_dataframe()
    np.testing.assert_array_equal(df_lazy.to_numpy(), df_eager.to_numpy())
    assert list(df_lazy.columns) == list(df_eager.columns)


def test_fields_stay_frozen_required_and_compared(result):
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.theta = np.zeros((41, 2))
    names = [f.name for f in dataclasses.fields(SolveResult)]
    assert names[11:16] == list(SAMPLE_FIELDS)
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(SolveResult) if f.name in SAMPLE_FIELDS)
    with pytest.raises(TypeError, match="theta"):
        SolveResult(**{f.name: getattr(result, f.name) for f in dataclasses.fields(SolveResult) if f.name != "theta"})
    assert result == result
    with pytest.raises(ValueError):     # arrays compare elementwise, as they always did
        result == _eager(result)        # noqa: B015
    changed = dataclasses.replace(result, cost=1.0)
    assert changed.cost == 1.0 and not _unmade(changed)
    np.testing.assert_array_equal(changed.torque, result.torque)
    assert isinstance(SolveResult.theta.__doc__, str)


@pytest.mark.parametrize("read_first", [(), ("theta",), SAMPLE_FIELDS])
def test_pickling_keeps_what_is_made_and_makes_the_rest(read_first):
    r = armtraj.solve("ctc", **H_MOVE)
    for k in read_first:
        getattr(r, k)
    back = pickle.loads(pickle.dumps(r))
    assert _unmade(back) == _unmade(r) == set(SAMPLE_FIELDS) - set(read_first)
    for k in SAMPLE_FIELDS:
        np.testing.assert_array_equal(getattr(back, k), getattr(r, k))
    assert back.cost == r.cost and back.elbow_range == r.elbow_range and back.status == r.status


def test_a_copy_shares_the_work_not_the_fields():
    r = armtraj.solve("ctc", **H_MOVE)
    c = copy.copy(r)
    theta = c.theta
    assert "theta" in _unmade(r)                       # the original's field is still to be read ...
    assert r.theta is theta                            # ... and gets the array the copy made
    assert len(pickle.dumps(armtraj.solve("ctc", **H_MOVE))) < len(pickle.dumps(_eager(r)))


def test_the_joint_limit_verdict_is_decided_without_the_samples():
    r = armtraj.solve("ctc", start_angles=np.radians([33.0, 7.0]), end_angles=np.radians([117.0, 5.0]),
                      duration=0.4, plane="sagittal", viscosity="table")
    assert _unmade(r) == set(SAMPLE_FIELDS) and r.within_joint_limits is False
    lo, hi = r.elbow_range
    assert isinstance(lo, float) and lo < 0 < hi < np.pi
    # the verdict's 401 samples are the trajectory's, to rounding
    elbow = r.trajectory.theta(r.trajectory.sample_times(401))[:, 1]
    assert lo == pytest.approx(elbow.min(), abs=1e-14) and hi == pytest.approx(elbow.max(), abs=1e-14)


def test_samples_of_a_diverged_solve_make_no_warnings():
    # coefficients as a diverged Newton iteration leaves them: the torques overflow
    traj = SpectralTrajectory(armtraj.Arm(), "horizontal", 0.5, [0.5, 1.5], [1.0, 1.0], coeffs=np.full((5, 2), 1e160))
    with pytest.warns(RuntimeWarning, match="overflow"):
        traj.samples(11)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        torque = LazySamples(traj, np.zeros((2, 2)), 11).array("torque")   # reported by the status, not warnings
    assert not np.all(np.isfinite(torque))


def test_closed_forms_and_via_points_have_their_samples(result):
    hj = armtraj.solve("hj", samples=11, **H_MOVE)
    assert hj.theta.shape == (11, 2) and hj.within_joint_limits
    np.testing.assert_allclose(hj.hand[[0, -1]], [H_MOVE["start"], H_MOVE["end"]], atol=1e-12)
    via = armtraj.solve_via("ctc", (-0.15, 0.35), (0.20, 0.40), 0.77, [(0.05, 0.48)], via_times=[0.25], samples=11)
    assert via.torque.shape == (11, 2) and via.within_joint_limits


def test_batch_construction_stores_every_field_once(result):
    fields = {f.name: vars(result)[f.name] for f in dataclasses.fields(SolveResult)}
    common = {k: fields.pop(k) for k in ("criterion", "plane", "arm")}
    (made,) = SolveResult._batch(common, [fields])
    assert vars(made) == vars(result) and _unmade(made) == set(SAMPLE_FIELDS)      # the same objects, unmade
    assert made.to_dict() == result.to_dict() and repr(made) == repr(result)
    for bad in (dict(fields, colour="red"), {k: v for k, v in fields.items() if k != "cost"},
                dict(fields, plane="horizontal")):
        with pytest.raises(TypeError, match="missing, unknown or given twice"):
            SolveResult._batch(common, [bad])
