"""The pandas bridge and compact reprs: DataFrame shapes, column names and units, values equal to
the result's arrays, plain dicts through json and pandas, and reprs of bounded length."""

import io
import json
from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from armtraj.io.extraction import extraction_csv_columns

import armtraj
from armtraj import InputError
from armtraj._solvers.batch import BatchResult
from armtraj._solvers import frames
from armtraj._solvers.frames import handwriting_frame, handwriting_repr, plain
from armtraj.analysis.compare import CompareOptions, analyse, movement_columns, movements_csv_text, synthetic_movements
from armtraj.analysis.extract import extract_via_points
from armtraj.analysis.handwriting import handwriting_experiment

P0, P1, T = (-0.1, 0.35), (0.2, 0.45), 0.6

SAMPLE_COLUMNS_H = [
    "t_s",
    "shoulder_rad",
    "elbow_rad",
    "shoulder_vel_rad_s",
    "elbow_vel_rad_s",
    "shoulder_acc_rad_s2",
    "elbow_acc_rad_s2",
    "x_m",
    "y_m",
    "vx_m_s",
    "vy_m_s",
    "ax_m_s2",
    "ay_m_s2",
    "speed_m_s",
    "shoulder_torque_N_m",
    "elbow_torque_N_m",
    "shoulder_torque_rate_N_m_s",
    "elbow_torque_rate_N_m_s",
]
SAMPLE_COLUMNS_S = [c.replace("y_m", "z_m") for c in SAMPLE_COLUMNS_H]
UNITS = {
    "t_s": "s",
    "shoulder_rad": "rad",
    "shoulder_vel_rad_s": "rad/s",
    "shoulder_acc_rad_s2": "rad/s^2",
    "x_m": "m",
    "vx_m_s": "m/s",
    "ax_m_s2": "m/s^2",
    "speed_m_s": "m/s",
    "shoulder_torque_N_m": "N*m",
    "shoulder_torque_rate_N_m_s": "N*m/s",
}
COST = armtraj.SolverOptions(certificate="cost")


def _only_plain(obj, path="d"):
    """Paths of values that are not plain Python types (exact types: no numpy, no enum subclasses)."""
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in _only_plain(v, f"{path}[{k!r}]")]
    if isinstance(obj, list):
        return [p for i, v in enumerate(obj) for p in _only_plain(v, f"{path}[{i}]")]
    return [] if obj is None or type(obj) in (int, float, str, bool) else [f"{path}: {type(obj).__name__}"]


@pytest.fixture(scope="module")
def aj():
    return armtraj.solve("aj", P0, P1, T, samples=51)


@pytest.fixture(scope="module")
def batch():
    starts = np.array([[-0.1, 0.35], [0.0, 0.30], [0.1, 0.30]])
    ends = np.array([[0.2, 0.45], [0.1, 0.50], [-0.1, 0.45]])
    return (
        starts,
        ends,
        armtraj.solve_many(
            "ctc", starts, ends, [0.5, 0.6, 0.7], viscosity="table", options=COST, samples=21, backend="serial"
        ),
    )


# -- one movement -------------------------------------------------------------------------------


def test_solve_frame_columns_units_and_values(aj):
    df = aj.to_dataframe()
    assert df.shape == (51, 18) and list(df.columns) == SAMPLE_COLUMNS_H
    for col, unit in UNITS.items():
        assert df.attrs["units"][col] == unit
    np.testing.assert_array_equal(df["t_s"], aj.t)
    np.testing.assert_array_equal(df[["shoulder_rad", "elbow_rad"]], aj.theta)
    np.testing.assert_array_equal(df[["x_m", "y_m"]], aj.hand)
    np.testing.assert_array_equal(df["speed_m_s"], aj.speed)
    np.testing.assert_array_equal(df[["shoulder_torque_N_m", "elbow_torque_N_m"]], aj.torque)
    # the angle-jerk closed form, Eq. (5): theta' = dtheta sigma'(s) / T, theta'' = dtheta sigma''(s) / T^2
    s = aj.t / T
    d = aj.theta[-1] - aj.theta[0]
    vel = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / T, d)
    acc = np.outer((60 * s - 180 * s**2 + 120 * s**3) / T**2, d)
    np.testing.assert_allclose(df[["shoulder_vel_rad_s", "elbow_vel_rad_s"]], vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(df[["shoulder_acc_rad_s2", "elbow_acc_rad_s2"]], acc, rtol=0, atol=1e-10)
    # hand velocity against speed, torque rate against the torque's own time derivative
    np.testing.assert_allclose(np.hypot(df["vx_m_s"], df["vy_m_s"]), aj.speed, rtol=1e-12, atol=1e-14)
    fine = armtraj.solve("aj", P0, P1, T, samples=2001)
    rate = np.gradient(fine.torque, fine.t, axis=0)
    np.testing.assert_allclose(
        fine.to_dataframe()[["shoulder_torque_rate_N_m_s", "elbow_torque_rate_N_m_s"]][5:-5],
        rate[5:-5],
        rtol=0,
        atol=2e-3 * np.abs(rate).max(),
    )


def test_solve_frame_attrs(aj):
    a = aj.to_dataframe().attrs
    assert a["criterion"] == "angle-jerk" and a["plane"] == "horizontal" and a["duration_s"] == T
    assert a["cost"] == aj.cost and a["cost_units"] == "rad^2/s^5"
    assert a["status"] == "closed-form" and type(a["status"]) is str and a["converged"] is True
    assert a["K"] is None and a["armtraj_version"] == armtraj.__version__
    assert a["viscosity_N_m_s_rad"] == [[0.0, 0.0], [0.0, 0.0]]


def test_sagittal_frame_uses_x_and_z():
    r = armtraj.solve("hj", (0.3, -0.1), (0.35, 0.2), 0.5, plane="sagittal", samples=11)
    df = r.to_dataframe()
    assert list(df.columns) == SAMPLE_COLUMNS_S
    np.testing.assert_array_equal(df[["x_m", "z_m"]], r.hand)
    np.testing.assert_allclose(np.hypot(df["vx_m_s"], df["vz_m_s"]), r.speed, rtol=1e-12, atol=1e-14)
    assert df.attrs["units"]["vz_m_s"] == "m/s" and df.attrs["cost_units"] == "m^2/s^5"


def test_torque_rate_uses_the_results_viscosity(batch):
    r = batch[2][1]
    B = np.array([[0.7, 0.18], [0.18, 0.8]])
    np.testing.assert_allclose(r.viscosity, B)
    df = r.to_dataframe()
    np.testing.assert_allclose(
        df[["shoulder_torque_N_m", "elbow_torque_N_m"]], r.trajectory.torque(r.t, B=B), rtol=1e-10, atol=1e-10
    )
    np.testing.assert_allclose(
        df[["shoulder_torque_rate_N_m_s", "elbow_torque_rate_N_m_s"]],
        r.trajectory.torque_rate(r.t, B=B),
        rtol=1e-12,
        atol=1e-12,
    )
    assert df.attrs["K"] == r.basis_size and isinstance(df.attrs["K"], int)


# -- plain dicts ----------------------------------------------------------------------------------


def test_to_dict_document_is_plain_and_json(batch):
    for r in (batch[2][0], armtraj.solve("hj", P0, P1, T, samples=5)):
        d = r.to_dict()
        assert _only_plain(d) == []
        assert type(d["status"]) is str and d["status"] == r.status
        back = json.loads(json.dumps(d))
        assert back["cost"] == r.cost and back["theta"] == np.asarray(r.theta).tolist()


@pytest.mark.parametrize("orient", ["list", "records"])
def test_to_dict_tables_through_pandas_and_json(aj, orient):
    df = aj.to_dataframe()
    d = aj.to_dict(orient)
    assert _only_plain(d if orient == "list" else {"r": d}) == []
    pd.testing.assert_frame_equal(pd.DataFrame(d), df, check_exact=True)
    text = json.dumps(d)
    back = pd.read_json(io.StringIO(text), orient="records" if orient == "records" else "columns", precise_float=True)
    assert list(back.columns) == list(df.columns)
    np.testing.assert_array_equal(back.to_numpy(), df.to_numpy())  # json keeps doubles bit for bit


def test_to_dict_rejects_unknown_orient(aj):
    with pytest.raises(InputError, match="orient: expected one of document, list, records, got 'table'"):
        aj.to_dict("table")


def test_plain_converts_numpy_and_enums():
    out = plain(
        {
            "a": np.float32(1.5),
            "b": np.int64(3),
            "c": np.bool_(True),
            4: (np.arange(2), None),
            "s": armtraj._solvers.status.Status.CONVERGED,
        }
    )
    assert out == {"a": 1.5, "b": 3, "c": True, "4": [[0, 1], None], "s": "converged"}
    assert _only_plain(out) == []
    with pytest.raises(TypeError, match="object"):
        plain(object())


# -- batches --------------------------------------------------------------------------------------


def test_batch_result_is_a_sequence(batch):
    _, _, res = batch
    assert isinstance(res, BatchResult) and isinstance(res, Sequence)
    assert len(res) == 3 and res[0] is res.results[0] and res[-1] is res.results[2]
    assert [r.duration for r in res] == [0.5, 0.6, 0.7] and list(res) == list(res.results)
    sub = res[1:]
    assert isinstance(sub, BatchResult) and len(sub) == 2 and sub[0] is res[1]


def test_batch_frame_one_row_per_movement(batch):
    starts, ends, res = batch
    df = res.to_dataframe()
    assert df.shape == (3, 20)
    assert list(df.columns[:12]) == [
        "movement",
        "criterion",
        "plane",
        "duration_s",
        "start_shoulder_rad",
        "start_elbow_rad",
        "end_shoulder_rad",
        "end_elbow_rad",
        "start_x_m",
        "start_y_m",
        "end_x_m",
        "end_y_m",
    ]
    np.testing.assert_allclose(df[["start_x_m", "start_y_m"]], starts, rtol=0, atol=1e-12)
    np.testing.assert_allclose(df[["end_x_m", "end_y_m"]], ends, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(df["duration_s"], [0.5, 0.6, 0.7])
    assert df["cost"].tolist() == [r.cost for r in res]
    assert df["K"].tolist() == [r.basis_size for r in res] and str(df["K"].dtype) == "Int64"
    assert df["status"].tolist() == ["converged"] * 3 and df["converged"].all()
    assert df["iterations"].tolist() == [r.iterations for r in res]
    assert df["solve_time_s"].tolist() == [r.solve_time_s for r in res]
    np.testing.assert_array_equal(df[["start_shoulder_rad", "start_elbow_rad"]], [r.theta[0] for r in res])
    assert df.attrs["units"]["cost"] == "N^2*m^2/s" and df.attrs["criterion"] == "commanded-torque-change"
    rec = res.to_dict("records")
    assert _only_plain({"r": rec}) == [] and rec[1]["K"] == res[1].basis_size
    back = pd.read_json(io.StringIO(json.dumps(rec)), orient="records", precise_float=True)
    assert back["cost"].tolist() == df["cost"].tolist()


def test_batch_frame_ends_from_the_trajectory_or_the_samples(batch):
    _, _, res = batch
    fields = (
        "criterion",
        "plane",
        "duration",
        "cost",
        "status",
        "converged",
        "basis_size",
        "iterations",
        "viscosity_iterations",
        "within_joint_limits",
        "solve_time_s",
        "theta",
        "hand",
    )
    # result-like objects without a trajectory: the ends are their first and last samples
    bare = [SimpleNamespace(**{k: getattr(r, k) for k in fields}, trajectory=None) for r in res]
    ends = [
        "start_shoulder_rad",
        "start_elbow_rad",
        "end_shoulder_rad",
        "end_elbow_rad",
        "start_x_m",
        "start_y_m",
        "end_x_m",
        "end_y_m",
    ]
    want = frames.batch_frame(bare)[ends].to_numpy()
    np.testing.assert_array_equal(frames.batch_frame(res.results)[ends].to_numpy(), want)
    assert want[0, 3] == res[0].theta[-1, 1] and want[2, 6] == res[2].hand[-1, 0]


def test_batch_long_frame(batch):
    _, _, res = batch
    long = res.to_dataframe(long=True)
    assert long.shape == (3 * 21, 19) and list(long.columns) == ["movement"] + SAMPLE_COLUMNS_H
    pd.testing.assert_frame_equal(res.samples_frame(), long)
    assert long["movement"].tolist() == [k for k in range(3) for _ in range(21)]
    part = long[long["movement"] == 2].drop(columns="movement").reset_index(drop=True)
    np.testing.assert_array_equal(part.to_numpy(), res[2].to_dataframe().to_numpy())


def test_batch_document_and_empty_batch(batch):
    _, _, res = batch
    d = res.to_dict()
    assert d["n_movements"] == 3 and d["results"][2] == res[2].to_dict() and _only_plain(d) == []
    empty = armtraj.solve_many("aj", np.zeros((0, 2)), np.zeros((0, 2)), 0.5)
    assert isinstance(empty, BatchResult) and len(empty) == 0 and list(empty) == []
    assert repr(empty) == "<BatchResult: 0 movements>"
    assert empty.to_dataframe().shape == (0, 20) and empty.samples_frame().shape[0] == 0


def test_batch_with_unconverged_members():
    a = np.radians([[20, 100], [30, 90]])
    b = np.radians([[80, 40], [60, 60]])
    res = armtraj.solve_many("tc", start_angles=a, end_angles=b, durations=0.5, backend="serial", basis_size=4)
    df = res.to_dataframe()
    assert not df["converged"].any() and df["status"].tolist() == [r.status for r in res]
    text = repr(res)
    assert "0 converged" in text and f"2 {res[0].status}" in text and len(text) < 300


# -- via points -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def via():
    return armtraj.solve_via("aj", P0, P1, T, via=[(0.05, 0.48), (0.12, 0.47)], via_times=[0.24, 0.42], samples=61)


def test_via_frames(via):
    df = via.to_dataframe()
    assert df.shape == (61, 19) and list(df.columns) == ["t_s", "segment"] + SAMPLE_COLUMNS_H[1:]
    t = df["t_s"].to_numpy()
    expected = np.where(t <= 0.24, 0, np.where(t <= 0.42, 1, 2))
    np.testing.assert_array_equal(df["segment"], expected)
    assert df.attrs["via_times_s"] == [0.24, 0.42] and df.attrs["times_method"] == "given"
    vp = via.via_points_frame()
    assert list(vp.columns) == ["via", "t_s", "x_m", "y_m", "shoulder_rad", "elbow_rad", "initial_t_s"]
    np.testing.assert_array_equal(vp["via"], [1, 2])
    np.testing.assert_array_equal(vp["t_s"], via.via_times)
    np.testing.assert_array_equal(vp[["x_m", "y_m"]], via.via_hand)
    np.testing.assert_array_equal(vp[["shoulder_rad", "elbow_rad"]], via.via_angles)
    seg = via.segments_frame()
    assert seg.shape == (3, 6)
    np.testing.assert_allclose(seg["duration_s"], [0.24, 0.18, 0.18], rtol=1e-12)
    assert seg["cost"].sum() == pytest.approx(via.cost, rel=1e-10)
    d = via.to_dict()
    assert _only_plain(d) == [] and d["via_times"] == [0.24, 0.42]
    pd.testing.assert_frame_equal(pd.DataFrame(via.to_dict("list")), df, check_exact=True)


def test_via_repr(via):
    text = repr(via)
    assert text.startswith("<ViaResult angle-jerk, horizontal, T = 0.6 s: closed-form, cost = ")
    assert "2 via points at t = 0.24, 0.42 s; times given" in text
    assert len(text.splitlines()) == 2 and len(text) < 300
    assert "<table>" in via._repr_html_() and "0.24, 0.42 s" in via._repr_html_()


# -- reprs ----------------------------------------------------------------------------------------


def test_solve_repr_is_short(batch, aj):
    r = batch[2][0]
    text = repr(r)
    assert text == (
        f"<SolveResult commanded-torque-change, horizontal, T = 0.5 s: converged, "
        f"cost = {r.cost:.4g} N^2*m^2/s, K = {r.basis_size}, 21 samples>"
    )
    big = armtraj.solve("aj", P0, P1, T, samples=20000)
    assert len(repr(big)) < 300 and "20000 samples" in repr(big)
    html = aj._repr_html_()
    assert html.startswith("<table><caption>SolveResult</caption>") and "rad^2/s^5" in html


def test_batch_repr(batch):
    _, _, res = batch
    text = repr(res)
    lo, hi = min(r.cost for r in res), max(r.cost for r in res)
    assert text.startswith("<BatchResult: 3 commanded-torque-change movements, horizontal: 3 converged\n")
    assert f"cost {lo:.4g} to {hi:.4g} N^2*m^2/s; T 0.5 to 0.7 s" in text and len(text) < 300
    assert "<table>" in res._repr_html_()


def test_trajectory_reprs(aj, via, batch):
    assert repr(aj.trajectory) == "<SpectralTrajectory horizontal, T = 0.6 s, no Jacobi correction>"
    assert repr(via.trajectory) == "<PiecewiseTrajectory horizontal, T = 0.6 s, 3 segments, no Jacobi correction>"
    r = batch[2][0]
    assert repr(r.trajectory) == f"<SpectralTrajectory horizontal, T = 0.5 s, K = {r.basis_size}>"
    hj = armtraj.solve("hj", P0, P1, T, samples=3)
    assert repr(hj.trajectory) == "<HandSplineTrajectory horizontal, T = 0.6 s>"


# -- analysis results ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def extraction():
    t = np.linspace(0.0, T, 121)
    xy = armtraj.solve_via("aj", P0, P1, T, via=[(0.1, 0.5)], via_times=[0.25], samples=121).hand
    return extract_via_points(t, xy, 0.002, criterion="aj", segment="none")


def test_extraction_frames_and_repr(extraction):
    e = extraction
    df = e.to_dataframe()
    assert tuple(df.columns) == extraction_csv_columns() and len(df) == len(e.t)  # the columns of extract --csv
    np.testing.assert_array_equal(df[["x_filtered_m", "y_filtered_m"]], e.filtered)
    np.testing.assert_array_equal(df[["x_recorded_m", "y_recorded_m"]], e.recorded_on_grid)
    np.testing.assert_array_equal(df[["x_m", "y_m"]], e.hand)
    assert df["error_filtered_m"].max() == pytest.approx(e.max_error, rel=1e-12)
    assert df.attrs["count"] == e.count and df.attrs["units"]["error_filtered_m"] == "m"
    assert df["error_recorded_m"].max() == pytest.approx(e.recorded_max_error, rel=1e-12)
    vp = e.via_points_frame()
    assert list(vp.columns) == ["via", "index", "t_s", "x_m", "y_m"] and len(vp) == e.count
    np.testing.assert_array_equal(vp["index"], e.via_index)
    np.testing.assert_array_equal(vp[["x_m", "y_m"]], e.via)
    text = repr(e)
    assert text.startswith(f"<ExtractionResult angle-jerk: {e.count} via point") and len(text) < 300
    assert "within tolerance 0.002 m (max)" in text and "<table>" in e._repr_html_()
    assert _only_plain(e.to_dict()) == []


def test_compare_frames_equal_movements_csv():
    recs, arms = synthetic_movements("AJ", n_movements=2, seed=3)
    an = analyse(recs, arms, CompareOptions(criteria=("HJ", "AJ")), workers=1)
    df = an.to_dataframe()
    csv = pd.read_csv(io.StringIO(movements_csv_text(an.movements, "horizontal")))
    assert list(df.columns) == list(csv.columns) == list(movement_columns("horizontal")) and len(df) == 4
    num = [c for c in df.columns if df[c].dtype.kind == "f"]
    np.testing.assert_array_equal(df[num].to_numpy(), csv[num].to_numpy())
    assert df["criterion"].tolist() == csv["criterion"].tolist() == ["HJ", "AJ", "HJ", "AJ"]
    assert df.attrs["units"]["mse_velocity_m2_per_s2"] == "m^2/s^2" and df.attrs["units"]["start_y_m"] == "m"
    m = an.movements[0]
    assert m.to_dataframe().shape == (2, len(csv.columns))
    for text in (repr(m), repr(an)):
        assert len(text) < 300
    assert repr(an) == "<Analysis: 2 of 2 movements analysed, 0 skipped; horizontal; criteria HJ AJ>"


def _check_handwriting(h):
    df = h.to_dataframe() if hasattr(h, "to_dataframe") else handwriting_frame(h)
    n = h.via_count
    n_sets = len(h.errors_b)
    assert df.shape == (n_sets, 5 + 2 * n)
    assert list(df.columns[:4]) == ["set", "err_b_m", "err_c_m", "converged_b"]
    np.testing.assert_array_equal(df["err_b_m"], h.errors_b)
    np.testing.assert_array_equal(df["err_c_m"], h.errors_c)
    np.testing.assert_array_equal(df[[f"random_t{i + 1}_s" for i in range(n)]], h.random_times)
    np.testing.assert_array_equal(df[[f"optimized_t{i + 1}_s" for i in range(n)]], h.optimized_times)
    assert df["final_cost"].tolist() == [c[-1] for c in h.cost_histories]
    assert df.attrs["err_a_m"] == h.err_a and df.attrs["units"]["err_b_m"] == "m"
    text = handwriting_repr(h)
    assert text.startswith(f"<{type(h).__name__} {h.name}: {n} via points, {n_sets} random sets") and len(text) < 300
    assert "a 0.001, b 0.002, c 0.003" in text or not isinstance(h, SimpleNamespace)


def test_handwriting_frame_from_attributes():
    """The frame reads the documented attributes of a HandwritingResult (here on a stand-in object)."""
    rt = np.array([[0.2, 0.4], [0.25, 0.35], [0.1, 0.3]])
    h = SimpleNamespace(
        name="demo",
        t=np.linspace(0.0, 0.6, 7),
        via_count=2,
        errors_b=np.array([1e-3, 2e-3, 3e-3]),
        errors_c=np.array([4e-3, 5e-3, 6e-3]),
        converged_b=[True, False, True],
        random_times=rt,
        optimized_times=rt + 0.01,
        cost_histories=[[5.0, 4.0], [6.0, 5.5, 5.4], [7.0]],
        err_a=0.001,
        err_b=0.002,
        err_c=0.003,
        via_times_extracted=np.array([0.22, 0.38]),
        settings={"criterion": "commanded-torque-change"},
    )
    _check_handwriting(h)
    assert handwriting_frame(h).attrs["units"]["final_cost"] == "N^2*m^2/s"


def test_handwriting_experiment_frame(extraction):
    t = np.linspace(0.0, T, 121)
    h = handwriting_experiment(
        t, extraction.data, tolerance=0.002, criterion="aj", viscosity=None, n_sets=2, half=False, workers=1
    )
    _check_handwriting(h)
