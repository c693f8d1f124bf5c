"""solve_many: batches equal one-by-one solves, serially, over processes and on a local Dask cluster."""

import numpy as np
import pytest

import armtraj
from armtraj._solvers import batch
from armtraj import InputError

STARTS = np.array([[-0.15, 0.30], [0.0, 0.35], [0.10, 0.25], [-0.05, 0.45], [0.2, 0.4]])
ENDS = np.array([[0.20, 0.45], [0.15, 0.50], [-0.1, 0.40], [0.15, 0.30], [-0.1, 0.3]])
DUR = np.array([0.5, 0.6, 0.7, 0.8, 0.9])


# the one-by-one path (the residual certificate): a batch gives exactly the results of armtraj.solve
RESIDUAL = armtraj.SolverOptions(certificate="residual")


def _same(a, b):
    assert a.criterion == b.criterion and a.status == b.status and a.basis_size == b.basis_size
    assert a.cost == b.cost
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.viscosity, b.viscosity)


@pytest.fixture(scope="module")
def one_by_one():
    return [armtraj.solve("ctc", s, e, d, viscosity="table", options=RESIDUAL) for s, e, d in zip(STARTS, ENDS, DUR)]


@pytest.mark.parametrize("backend", ["serial", "process"])
def test_batch_equals_one_by_one(one_by_one, backend):
    res = armtraj.solve_many(
        "ctc", STARTS, ENDS, DUR, viscosity="table", backend=backend, workers=2, chunk_size=2, options=RESIDUAL
    )
    assert len(res) == len(one_by_one)
    for a, b in zip(res, one_by_one):
        _same(a, b)


def test_dask_local_cluster_equals_one_by_one(one_by_one):
    pytest.importorskip("distributed")
    res = armtraj.solve_many(
        "ctc", STARTS, ENDS, DUR, viscosity="table", backend="dask", workers=2, chunk_size=2, options=RESIDUAL
    )
    for a, b in zip(res, one_by_one):
        _same(a, b)


def test_angles_one_duration_and_unconverged_members():
    a = np.radians([[20, 100], [30, 90]])
    b = np.radians([[80, 40], [60, 60]])
    res = armtraj.solve_many("tc", start_angles=a, end_angles=b, durations=0.5, backend="serial", basis_size=4)
    assert [r.converged for r in res] == [False, False]  # reported, the batch goes on
    with pytest.raises(armtraj.ConvergenceError):
        armtraj.solve_many(
            "tc", start_angles=a, end_angles=b, durations=0.5, backend="serial", basis_size=4, throw=True
        )
    ok = armtraj.solve_many("aj", start_angles=a, end_angles=b, durations=0.5, backend="serial")
    assert [r.duration for r in ok] == [0.5, 0.5]


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(starts=STARTS, ends=ENDS[:3], durations=DUR), "expected 5 rows"),
        (dict(starts=STARTS, ends=ENDS, durations=DUR[:2]), "durations"),
        (dict(starts=STARTS, ends=ENDS, durations=DUR, backend="spark"), "backend"),
        (dict(starts=STARTS, ends=ENDS, durations=DUR, workers=0), "workers"),
        (dict(starts=STARTS, durations=DUR), "required"),
    ],
)
def test_bad_batch_input(kw, match):
    with pytest.raises(InputError, match=match):
        armtraj.solve_many("aj", **kw)


# ---- stacked batches: the "cost" certificate with a constant viscosity -----------------------

COST = armtraj.SolverOptions(certificate="cost")


def _close(a, b):
    assert a.criterion == b.criterion and a.status == b.status and a.basis_size == b.basis_size
    assert a.iterations == b.iterations and a.cost_change == pytest.approx(b.cost_change, rel=1e-6, abs=1e-15)
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    np.testing.assert_allclose(a.trajectory.coeffs, b.trajectory.coeffs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.torque, b.torque, rtol=1e-10, atol=1e-10)


@pytest.fixture(scope="module")
def stacked_one_by_one():
    return [
        armtraj.solve("ctc", s, e, d, viscosity="table", options=COST, samples=21) for s, e, d in zip(STARTS, ENDS, DUR)
    ]


@pytest.mark.parametrize("backend,chunk", [("serial", None), ("serial", 2), ("thread", 2), ("process", 2), ("dask", 2)])
def test_stacked_batch_equals_one_by_one(stacked_one_by_one, backend, chunk):
    if backend == "dask":
        pytest.importorskip("distributed")
    res = armtraj.solve_many(
        "ctc",
        STARTS,
        ENDS,
        DUR,
        viscosity="table",
        options=COST,
        samples=21,
        backend=backend,
        workers=2,
        chunk_size=chunk,
    )
    assert all(r.converged for r in res)
    for a, b in zip(res, stacked_one_by_one):
        _close(a, b)
        np.testing.assert_allclose(a.hand[[0, -1]], [b.hand[0], b.hand[-1]], atol=1e-12)


def test_a_large_stacked_batch_runs_on_threads_by_default(monkeypatch):
    """From 32 movements on, a stacked batch runs on a thread per core (the default backend), and
    gives, field for field, what one thread gives."""
    from armtraj._parallel import map_chunks as real

    used = []

    def spy(*a, **kw):
        used.append((kw["backend"], kw["chunk_size"]))
        return real(*a, **kw)

    monkeypatch.setattr(batch, "map_chunks", spy)
    rng = np.random.default_rng(4)
    a = np.radians(np.stack([rng.uniform(0, 90, 40), rng.uniform(30, 140, 40)], -1))
    b = np.radians(np.stack([rng.uniform(0, 90, 40), rng.uniform(30, 140, 40)], -1))
    T = rng.uniform(0.3, 1.2, 40)
    many = armtraj.solve_many("ctc", start_angles=a, end_angles=b, durations=T, workers=2, samples=5)
    one = armtraj.solve_many("ctc", start_angles=a, end_angles=b, durations=T, backend="serial", samples=5)
    few = armtraj.solve_many("ctc", start_angles=a[:31], end_angles=b[:31], durations=T[:31], workers=2, samples=5)
    assert used[0] == ("thread", 10) and used[1] == ("serial", 40) and used[2] == ("serial", 31)
    for x, y in zip(many, one, strict=True):
        assert (x.status, x.iterations, x.basis_size, x.cost) == (y.status, y.iterations, y.basis_size, y.cost)
        np.testing.assert_array_equal(x.theta, y.theta)
        np.testing.assert_array_equal(x.viscosity, y.viscosity)
    assert len(few) == 31


def test_stacked_batch_with_angles_states_and_failures():
    a = np.radians([[20, 100], [30, 90], [-10, 140]])
    b = np.radians([[80, 40], [60, 60], [70, 25]])
    s1 = [[0.2, -0.1], [0.5, 0.0]]
    res = armtraj.solve_many(
        "tc", start_angles=a, end_angles=b, durations=[0.5, 0.9, 1.6], end_state=s1, plane="sagittal", options=COST
    )
    for k, r in enumerate(res):
        one = armtraj.solve(
            "tc",
            start_angles=a[k],
            end_angles=b[k],
            duration=[0.5, 0.9, 1.6][k],
            end_state=s1,
            plane="sagittal",
            options=COST,
        )
        _close(r, one)
        assert r.converged
    few = armtraj.SolverOptions(certificate="cost", cost_sizes=(5, 6))
    bad = armtraj.solve_many("tc", start_angles=a, end_angles=b, durations=1.6, options=few)
    assert [r.status for r in bad] == ["cost-not-certified"] * 3  # reported, the batch goes on
    with pytest.raises(armtraj.ConvergenceError, match="cost-not-certified"):
        armtraj.solve_many("tc", start_angles=a, end_angles=b, durations=1.6, options=few, throw=True)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(starts=STARTS, ends=ENDS, durations=[0.5, 0.6, -0.7, 0.8, 0.9]), "movement 2"),
        (dict(starts=STARTS, ends=np.vstack([ENDS[:4], [[0.9, 0.2]]]), durations=DUR), "ends.*reachable"),
        (
            dict(
                start_angles=np.radians([[20, 100], [30, 190]]),
                end_angles=np.radians([[80, 40], [60, 60]]),
                durations=0.5,
            ),
            "start_angles: elbow angle .* movement 1",
        ),
        (dict(starts=STARTS, ends=ENDS, durations=DUR, colour="red"), "unknown option"),
    ],
)
def test_bad_stacked_batch_input(kw, match):
    with pytest.raises(InputError, match=match):
        armtraj.solve_many("ctc", viscosity="table", options=COST, backend="serial", **kw)


def test_stacked_results_make_their_samples_when_read(stacked_one_by_one):
    from armtraj._solvers.point_to_point import SAMPLE_FIELDS, LazySamples

    def unmade(r):
        return {k for k in SAMPLE_FIELDS if isinstance(vars(r)[k], LazySamples)}

    res = armtraj.solve_many("ctc", STARTS, ENDS, DUR, viscosity="table", options=COST, samples=21)
    assert all(unmade(r) == set(SAMPLE_FIELDS) for r in res)
    # the verdict is decided for every movement, as armtraj.solve decides it, without the samples
    for a, b in zip(res, stacked_one_by_one):
        assert type(a.within_joint_limits) is bool and a.within_joint_limits == b.within_joint_limits
        assert all(type(x) is float for x in a.elbow_range)
        np.testing.assert_allclose(a.elbow_range, b.elbow_range, rtol=0, atol=1e-12)
    # the table of the movements reads the ends from the trajectories, not from samples
    df = res.to_dataframe()
    assert all(unmade(r) == set(SAMPLE_FIELDS) for r in res)
    for k, b in enumerate(stacked_one_by_one):
        np.testing.assert_allclose(df.loc[k, ["start_shoulder_rad", "start_elbow_rad"]], b.theta[0], atol=1e-12)
        np.testing.assert_allclose(df.loc[k, ["end_x_m", "end_y_m"]], b.hand[-1], atol=1e-12)
    assert res[2].t.shape == (21,) and res[2].t[-1] == DUR[2]
    assert unmade(res[2]) == set(SAMPLE_FIELDS) - {"t"} and unmade(res[1]) == set(SAMPLE_FIELDS)
    np.testing.assert_allclose(res[2].speed, stacked_one_by_one[2].speed, rtol=0, atol=1e-12)


def test_an_elbow_outside_its_range_is_judged_per_movement():
    a = np.radians([[33.0, 7.0], [20.0, 100.0]])
    b = np.radians([[117.0, 5.0], [80.0, 40.0]])
    res = armtraj.solve_many(
        "ctc", start_angles=a, end_angles=b, durations=0.4, plane="sagittal", viscosity="table", options=COST
    )
    assert [r.within_joint_limits for r in res] == [False, True]
    assert res[0].elbow_range[0] < 0 < res[1].elbow_range[0]
    for r in res:
        elbow = r.theta[:, 1]  # 101 samples: inside the 401 samples' range
        assert r.elbow_range[0] <= elbow.min() + 1e-12 and elbow.max() <= r.elbow_range[1] + 1e-12


def test_the_elbow_verdict_of_a_batch_is_that_of_its_samples():
    # the batch reads the elbow's row of the sampling's matrix products: the same numbers, bit for bit
    from armtraj._solvers.batch import _uniform_elbows
    from armtraj._solvers.kernels.stacked import sample
    from armtraj._solvers.point_to_point import LIMIT_SAMPLES
    from armtraj._solvers.problem import StackedProblems

    rng = np.random.default_rng(3)
    n = 9
    ths, thf = rng.uniform([-1, 0.3], [1, 2.5], (n, 2)), rng.uniform([-1, 0.3], [1, 2.5], (n, 2))
    probs = StackedProblems(
        armtraj.get_arm(None),
        "sagittal",
        rng.uniform(0.3, 1.5, n),
        ths,
        thf,
        np.zeros((n, 2, 2)),
        rng.normal(size=(n, 2, 2)),
        np.zeros((n, 2, 2)),
    )
    rows = np.array([0, 2, 3, 7, 8])
    for K in (4, 16, 33):
        U = rng.normal(size=(len(rows), 2, K + 1)) * 0.1
        want = sample(probs, rows, U, np.linspace(0.0, 1.0, LIMIT_SAMPLES), 0)[0][..., 1]
        assert _uniform_elbows(probs, rows, U).tobytes() == np.ascontiguousarray(want).tobytes()


def test_stacked_results_hold_what_results_hold():
    res = armtraj.solve_many(
        "ctc",
        STARTS,
        ENDS,
        DUR,
        viscosity="table",
        backend="serial",
        samples=5,
        options=armtraj.SolverOptions(certificate="cost"),
    )
    one = armtraj.solve("ctc", STARTS[0], ENDS[0], DUR[0], viscosity="table", samples=5)
    for r in res:
        assert list(vars(r)) == list(vars(one))  # every field, in the order of the fields
        assert type(r.duration) is float and type(r.elbow_range[0]) is float and type(r.within_joint_limits) is bool
        assert r.timings.keys() == {"solve", "total"} and r.timings is not res[0].timings or r is res[0]


def test_a_batchs_joint_limit_verdicts_are_made_once_when_first_read(monkeypatch):
    """solve_many makes no verdict until one is read, then all of its chunk's in one evaluation; a
    result pickled before any was read carries its own verdict, not its batch."""
    import pickle
    from armtraj._solvers import batch as B

    calls = []
    real = B._elbow_ranges
    monkeypatch.setattr(B, "_elbow_ranges", lambda probs, outs: calls.append(len(outs)) or real(probs, outs))
    ths = np.radians([[20.0, 100.0], [30.0, 90.0], [10.0, 170.0]])
    thf = np.radians([[80.0, 40.0], [60.0, 60.0], [40.0, 175.0]])
    res = armtraj.solve_many("tc", start_angles=ths, end_angles=thf, durations=0.5, backend="serial", samples=5)
    assert calls == []
    copy = pickle.loads(pickle.dumps(res[2]))
    assert calls == [3]
    assert len(pickle.dumps(res[2])) < len(pickle.dumps(res)) / 2  # not the whole batch
    one = [armtraj.solve("tc", start_angles=a, end_angles=b, duration=0.5, samples=5) for a, b in zip(ths, thf)]
    for r, o in zip(res, one):
        assert r.within_joint_limits == o.within_joint_limits and r.elbow_range == o.elbow_range
    assert copy.elbow_range == res[2].elbow_range and copy.within_joint_limits is res[2].within_joint_limits
    assert calls == [3]
