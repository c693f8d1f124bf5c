"""SolveResult: sample fields made from the trajectory when first read, with the behaviour of stored arrays."""

import copy
import dataclasses
import pickle
import warnings

import numpy as np
import pytest

import armtraj
from armtraj._solvers.point_to_point import SAMPLE_FIELDS, Deferred, LazySamples, SolveResult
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
    assert result.t.shape == (41,) and _unmade(result) == set(SAMPLE_FIELDS) - {"t"}  # t needs no evaluation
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
    with pytest.raises(ValueError):  # arrays compare elementwise, as they always did
        result == _eager(result)  # noqa: B015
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
    assert "theta" in _unmade(r)  # the original's field is still to be read ...
    assert r.theta is theta  # ... and gets the array the copy made
    assert len(pickle.dumps(armtraj.solve("ctc", **H_MOVE))) < len(pickle.dumps(_eager(r)))


def test_the_joint_limit_verdict_is_decided_without_the_samples():
    r = armtraj.solve(
        "ctc",
        start_angles=np.radians([33.0, 7.0]),
        end_angles=np.radians([117.0, 5.0]),
        duration=0.4,
        plane="sagittal",
        viscosity="table",
    )
    assert _unmade(r) == set(SAMPLE_FIELDS)
    assert isinstance(vars(r)["within_joint_limits"], Deferred)  # made when first read, as the samples
    assert r.within_joint_limits is False and vars(r)["within_joint_limits"] is False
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
        torque = LazySamples(traj, np.zeros((2, 2)), 11).array("torque")  # reported by the status, not warnings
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
    assert vars(made) == vars(result) and _unmade(made) == set(SAMPLE_FIELDS)  # the same objects, unmade
    assert made.to_dict() == result.to_dict() and repr(made) == repr(result)
    for bad in (
        dict(fields, colour="red"),
        {k: v for k, v in fields.items() if k != "cost"},
        dict(fields, plane="horizontal"),
    ):
        with pytest.raises(TypeError, match="missing, unknown or given twice"):
            SolveResult._batch(common, [bad])


# -- the fast paths of solve give what the general paths give, bit for bit ------------------------


def _public(r) -> dict:
    """Every field of r but the timings, arrays as bytes (bitwise comparison)."""
    out = {}
    for f in dataclasses.fields(r):
        if f.name in ("solve_time_s", "timings"):
            continue
        v = getattr(r, f.name)
        out[f.name] = (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v
    return out


@pytest.mark.parametrize(
    "crit, kw",
    [
        ("tc", dict(start_angles=(0.3, 1.6), end_angles=(0.9, 1.2), duration=0.6)),
        ("ctc", dict(start_angles=(0.3, 1.6), end_angles=(0.9, 1.2), duration=0.6, plane="sagittal")),
        ("ctc", dict(H_MOVE, start_state=[[0.3, -0.2], [1.0, 0.5]])),
        ("ctc", dict(start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.5, viscosity=[[0.5, 0.1], [0.1, 0.6]])),
    ],
)
def test_a_point_to_point_solve_is_the_planners(crit, kw):
    from armtraj._solvers.plan import Planner
    from armtraj._solvers.point_to_point import (
        check_state,
        common_inputs,
        criterion_viscosity,
        outcome_fields,
        plan_cost,
        trajectory_limit_fields,
        resolve_options,
    )
    from armtraj._model.kinematics import elbow_range

    r = armtraj.solve(crit, samples=11, **kw)
    # the planner's solve, as solve ran it before it called the stacked kernel itself
    kw = dict(kw)
    crit_, plane, arm, T, n, (ths, thf, ps, pf) = common_inputs(
        crit,
        kw.pop("plane", "horizontal"),
        None,
        kw.pop("duration"),
        11,
        kw.pop("start", None),
        kw.pop("end", None),
        kw.pop("start_angles", None),
        kw.pop("end_angles", None),
    )
    kind, B = criterion_viscosity(crit_, kw.pop("viscosity", None), arm)
    s0 = check_state("start_state", kw.pop("start_state", None))
    opts = resolve_options(None, None, None)
    plan = Planner(
        crit_, arm, plane, np.stack([ths, thf]), np.stack([ps, pf]), s0, np.zeros((2, 2)), kind, B, opts
    ).solve(np.array([0.0, T]))
    lo, hi, within = elbow_range(plan.trajectory.uniform_derivatives(401, 0)[0])
    ref = SolveResult(
        criterion=crit_,
        plane=plane,
        duration=T,
        arm=arm,
        viscosity=np.asarray(plan.B, float),
        trajectory=plan.trajectory,
        solve_time_s=0.0,
        cost=plan_cost(crit_, plan),
        elbow_range=(lo, hi),
        within_joint_limits=within,
        **dict(zip(SAMPLE_FIELDS, plan.trajectory.samples(11, plan.B))),
        **outcome_fields(plan.outcome, opts),
    )
    assert trajectory_limit_fields(plan.trajectory) == dict(elbow_range=(lo, hi), within_joint_limits=within)
    got, want = _public(r), _public(ref)
    got.pop("trajectory"), want.pop("trajectory")
    assert got == want
    assert type(r.elbow_range[0]) is float and type(r.within_joint_limits) is bool
    np.testing.assert_array_equal(r.trajectory.coeffs, plan.trajectory.coeffs)


def test_one_stacked_problem_is_the_stack_of_one():
    from armtraj._solvers.problem import Problem, StackedProblems

    arm = armtraj.get_arm(None)
    B, s0, s1 = np.array([[0.5, 0.1], [0.1, 0.6]]), np.array([[0.3, -0.2], [1.0, 0.5]]), np.zeros((2, 2))
    one = StackedProblems.single(arm, "sagittal", 0.7, np.array([0.3, 1.6]), (0.9, 1.2), B, s0, s1)
    prob = Problem.point_to_point(arm, "sagittal", 0.7, [0.3, 1.6], [0.9, 1.2], B, s0, s1)
    ref = StackedProblems.of([prob, prob])
    for name in ("T", "theta_start", "theta_end", "B", "start_state", "end_state"):
        a, b = getattr(one, name), getattr(ref, name)[:1]
        assert a.dtype == b.dtype and a.shape == b.shape and a.flags.c_contiguous and a.tobytes() == b.tobytes(), name
        assert not np.shares_memory(a, B) and not np.shares_memory(a, s0)
    assert vars(StackedProblems.of([prob])).keys() == vars(one).keys()


def test_make_checks_the_fields(result):
    fields = {f.name: vars(result)[f.name] for f in dataclasses.fields(SolveResult)}
    made = SolveResult._make({}, **fields)
    assert vars(made) == vars(result) and _unmade(made) == set(SAMPLE_FIELDS)
    defaults = {
        f.name
        for f in dataclasses.fields(SolveResult)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }
    required = {k: v for k, v in fields.items() if k not in defaults}
    short, other = SolveResult._make({}, **required), SolveResult._make(required)
    assert short.method is None and short.basis_size is None and short.viscosity_iterations == 0
    assert short.residual_history == [] and short.timings == {} and short.within_joint_limits is True
    assert short.timings is not other.timings and short.residual_history is not other.residual_history
    assert list(vars(short)) == list(fields)  # in the order of the fields
    with pytest.raises(TypeError, match=r"given twice: \['cost'\]"):
        SolveResult._make({"cost": 1.0}, **fields)
    with pytest.raises(TypeError, match=r"unknown or given twice: \['colour'\]"):
        SolveResult._make({"colour": "red"}, **fields)
    with pytest.raises(TypeError, match=r"missing: \['cost', 'theta'\]"):
        SolveResult._make({}, **{k: v for k, v in fields.items() if k not in ("cost", "theta")})


@pytest.mark.parametrize(
    "value",
    [
        (0.3, 1.6),
        [0, 2],
        (np.float64(0.3), 1),
        np.array([0.3, 1.6]),
        (True, 1.0),
        ("0.3", "1.6"),
        np.array([0.3, 1.6], np.float32),
        [10**30, 1],
        np.array([[0.3, 1.6]]),
        (0.3, float("inf")),
        (0.3,),
        [0.3 + 1j, 1.6],
        "ab",
        [10**400, 1],
        {0.3, 1.6},
        (0.3, None),
    ],
)
def test_two_numbers_are_read_as_numpy_reads_them(value):
    from armtraj._validate import vector2

    try:
        ref = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as e:
        ref = e
    if isinstance(ref, OverflowError):
        with pytest.raises(OverflowError):
            vector2("v", value)
        return
    if isinstance(ref, Exception) or ref.shape != (2,) or not np.all(np.isfinite(ref)):
        with pytest.raises(armtraj.InputError, match="^v: expected"):
            vector2("v", value)
        return
    got = vector2("v", value)
    assert got.dtype == np.float64 and got.shape == (2,) and got.tobytes() == ref.tobytes()
    assert (got is value) == (ref is value)


def test_a_cost_certified_result_is_made_of_its_outcome_fields():
    from armtraj._solvers.plan import certify_point
    from armtraj._solvers.point_to_point import cost_certified_result, outcome_fields, resolve_options

    arm, opts = armtraj.get_arm(None), resolve_options(None, None, None)
    o = certify_point(
        arm,
        "horizontal",
        0.6,
        np.array([0.3, 1.6]),
        np.array([0.9, 1.2]),
        arm.B,
        np.zeros((2, 2)),
        np.zeros((2, 2)),
        False,
        opts,
    )
    timings = {"solve": 1.0, "total": 2.0}
    r = cost_certified_result(
        o, opts, "commanded-torque-change", "horizontal", arm, 0.6, 2.0, timings, (0.5, 1.5), True, 11
    )
    lazy = vars(r)["t"]
    want = SolveResult._make(
        outcome_fields(o, opts),
        criterion="commanded-torque-change",
        plane="horizontal",
        duration=0.6,
        cost=o.cost,
        solve_time_s=2.0,
        arm=arm,
        viscosity=o.B,
        t=lazy,
        theta=lazy,
        hand=lazy,
        speed=lazy,
        torque=lazy,
        trajectory=o.trajectory,
        timings=timings,
        elbow_range=(0.5, 1.5),
        within_joint_limits=True,
    )
    assert list(vars(r)) == [f.name for f in dataclasses.fields(SolveResult)]
    assert all(vars(r)[k] is vars(want)[k] for k in vars(want))
    assert _unmade(r) == set(SAMPLE_FIELDS) and isinstance(lazy, LazySamples) and lazy.n == 11
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.cost = 1.0
    with pytest.raises(ValueError, match="residual"):
        cost_certified_result(
            dataclasses.replace(o, certificate="residual"),
            opts,
            "tc",
            "horizontal",
            arm,
            0.6,
            2.0,
            timings,
            (0.5, 1.5),
            True,
            11,
        )


@pytest.mark.parametrize("start, end, named", [((0.35, 1.7), (0.2, 0.4), "start"), ((0.1, 0.3), (0.2, 1.4), "end")])
def test_an_unreachable_position_is_named_by_one_error_alone(start, end, named):
    """The error names the position out of reach, and is not raised while handling another (a
    traceback would show both)."""
    with pytest.raises(armtraj.InputError, match=rf"^{named}: .* outside the reachable annulus") as info:
        armtraj.solve("ctc", start=start, end=end, duration=0.5)
    assert info.value.__context__ is None
