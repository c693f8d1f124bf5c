"""``armtraj reproduce`` (armtraj.reproduce, armtraj.plotting_reproduce, armtraj.cli_reproduce) on a shrunken run.

The run below is smaller than ``--quick`` (two basis sizes, one robustness movement, FIRM on a
coarse grid, no handwriting) and takes about 20-30 s; it checks the files, the keys of
results.json, the Table 2 rows and their '–' handling, and that our cost is never above a
converged baseline's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")

# one worker runs every test of this module (make test: --dist loadgroup), so that the run below,
# a module fixture, is made once and not on each worker the tests are spread over
pytestmark = pytest.mark.xdist_group("reproduce-run")

from armtraj.reproduce import compute as reproduce  # noqa: E402
from armtraj._errors import InputError  # noqa: E402
from armtraj.cli.reproduce import add as add_reproduce  # noqa: E402
from armtraj.reproduce.pipeline import run_reproduce  # noqa: E402

TINY = dataclasses.replace(
    reproduce.SIZES["quick"],
    name="tiny",
    fig1_K=(16, 40),
    fig2_iterations=20,
    fig3_movements=4,
    firm_n_grid=40,
    robustness_movements=1,
    robustness_factors=(0.0, 10.0),
    via_betas=(0.65,),
    handwriting_sets=0,
)

FIGURES = [
    "fig1_ep_vs_K.png",
    "fig2_ep_vs_iteration.png",
    "fig3_workspace.png",
    "fig4_ep_along.png",
    "fig5_6_via_path_speed.png",
    "fig7_via_convergence.png",
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "out"
    ticks: dict = {}

    def progress(stage, n, total):
        ticks[stage] = ticks.get(stage, 0) + n

    res = run_reproduce(out, TINY, progress=progress)
    return out, res, ticks


def _strict(text):
    def bad(c):
        raise ValueError(f"non-strict JSON constant {c}")

    return json.loads(text, parse_constant=bad)


def test_files_written(run):
    out, res, _ = run
    names = sorted(p.name for p in out.iterdir())
    for f in FIGURES + ["report.md", "results.json"]:
        assert f in names
    for f in FIGURES:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [n for n in names if n.endswith(".tmp")]
    assert not any(n.startswith("handwriting_") for n in names)  # handwriting disabled in this size


def test_progress_counts_every_unit_of_work(run):
    # Table 2's cases and the robustness grid report from a process pool (map_chunks' progress)
    _, _, ticks = run
    units = reproduce.work_units(TINY)
    assert {k: v for k, v in ticks.items() if k in units} == units
    assert ticks["start"] == ticks["figures"] == 0


def test_results_json(run):
    out, res, _ = run
    d = _strict((out / "results.json").read_text(encoding="utf-8"))
    for key in ("table2", "fig1", "fig2", "fig3", "fig4", "robustness", "via", "handwriting", "size", "timings"):
        assert key in d
    assert d["size"]["name"] == "tiny"
    rows = d["table2"]["rows"]
    methods = ["ours-galerkin", "ours-wada2001", "newton-like", "steepest-descent", "firm"]
    assert len(rows) == 4 * len(methods)
    for r in rows:
        for k in ("plane", "movement", "method", "cost", "converged"):
            assert k in r
        assert r["method"] in methods
        assert (r["cost"] is None) == (not r["converged"])  # '–' in the table is a null cost
    assert {(r["plane"], r["movement"]) for r in rows} == {
        ("horizontal", "1"),
        ("horizontal", "2"),
        ("sagittal", "1"),
        ("sagittal", "2"),
    }
    # numbers are finite where present
    assert all(math.isfinite(r["cost"]) for r in rows if r["cost"] is not None)


def test_ours_never_above_a_converged_baseline(run):
    _, res, _ = run
    rows = res["table2"]["rows"]
    for plane, mv in {(r["plane"], r["movement"]) for r in rows}:
        case = {r["method"]: r for r in rows if r["plane"] == plane and r["movement"] == mv}
        ours = case["ours-galerkin"]
        assert ours["converged"] and case["ours-wada2001"]["converged"]
        assert abs(case["ours-wada2001"]["cost"] - ours["cost"]) <= 1e-9 * ours["cost"]
        for m, r in case.items():
            if m.startswith("ours") or not r["converged"]:
                continue
            assert r["cost"] >= ours["cost"] * (1 - reproduce.OURS_LE_TOL), (plane, mv, m)
            assert r["ours_le"] in ("yes", "equal")
    assert res["table2"]["ours_le_all"]
    assert not res["table2"]["violations"]


def test_newton_fails_where_ours_converges(run):
    _, res, _ = run
    t2 = res["table2"]
    assert "horizontal 2" in t2["newton_failures_ours_converged"]  # the case of docs/baselines.md
    newton2 = next(
        r for r in t2["rows"] if r["plane"] == "horizontal" and r["movement"] == "2" and r["method"] == "newton-like"
    )
    assert not newton2["converged"] and newton2["cost"] is None and newton2["ours_le"] == "n/a"


def test_report(run):
    out, res, _ = run
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "our cost ≤ every converged baseline's" in text
    assert "CHECK FAILED" not in text
    assert "| horizontal | 2 | Newton-like | – (" in text  # '–' with the status
    for f in FIGURES:
        assert f"]({f})" in text
    assert "Skipped: disabled by the run size" in text
    assert "Table 2" in text and "Robustness" in text and "Figs. 5–7" in text


def test_figure_data(run):
    _, res, _ = run
    f1 = res["fig1"]
    assert len(f1["curves"]) == 4 * len(TINY.fig1_methods)
    for c in f1["curves"]:
        assert [r["K"] for r in c["rows"]] == list(TINY.fig1_K)
        assert c["rows"][-1]["ep_max"] < c["rows"][0]["ep_max"]  # |E|max falls with K
    for c in res["fig2"]["curves"]:
        assert len(c["history"]) == TINY.fig2_iterations
        assert c["converged"] and c["history"][-1] < 1e-3 * c["history"][0]
    assert len(res["fig3"]["movements"]) == TINY.fig3_movements
    f4 = res["fig4"]
    assert np.asarray(f4["ours"]).shape == (201, 2)
    assert f4["ours_max"] < f4["newton_max"]  # ours satisfies E-P better (Fig. 4)
    runs = {r["key"]: r for r in res["via"]["runs"]}
    assert set(runs) == {"initial", "wada2004-beta0.65", "optimal"}
    assert runs["optimal"]["converged"] and runs["optimal"]["cost"] <= min(r["cost"] for r in runs.values())
    assert not runs["wada2004-beta0.65"]["converged"]  # the 2-cycle of docs/via.md, shown as is


def test_robustness_summary(run):
    _, res, _ = run
    rb = res["robustness"]
    assert len(rb["rows"]) == TINY.robustness_movements * len(TINY.robustness_factors)
    for s in rb["summary"]:
        assert s["n"] == len(rb["rows"]) and 0 <= s["converged"] <= s["n"]
        assert s["below_ours"] == 0
    assert {s["method"] for s in rb["summary"]} == set(TINY.robustness_methods)


def test_run_progress_accepts_bool_or_callable(capsys):
    tick, close = reproduce._stage_progress(True, TINY)
    tick("fig1", 2)
    close()
    assert "reproduce: fig1" in capsys.readouterr().err
    seen = []
    tick, close = reproduce._stage_progress(lambda stage, n: seen.append((stage, n)), TINY)
    tick("fig3")
    assert seen == [("fig3", 1)]
    for off in (False, None):
        tick, close = reproduce._stage_progress(off, TINY)
        tick("fig1")
    assert capsys.readouterr().err == ""
    with pytest.raises(InputError, match="progress"):
        reproduce._stage_progress("yes", TINY)


def test_work_units_match_ticks():
    size = dataclasses.replace(TINY, fig1_K=(16,), fig1_methods=("galerkin",), fig3_movements=1)
    seen: dict = {}
    solutions = reproduce.workspace_solutions(size)

    def tick(stage, n=1):
        seen[stage] = seen.get(stage, 0) + n

    reproduce.fig1(size, solutions, tick)
    reproduce.fig3(size, solutions, tick)
    reproduce.handwriting(size, tick)
    units = reproduce.work_units(size)
    for stage in seen:
        assert seen[stage] == units[stage]


def test_handwriting_skipped_without_lasa(monkeypatch):
    from armtraj.analysis import datasets

    monkeypatch.setattr(datasets, "lasa_available", lambda: False)
    d, res = reproduce.handwriting(dataclasses.replace(TINY, handwriting_sets=3), lambda *a: None)
    assert d["skipped"] and "LASA" in d["reason"] and res is None


def test_sizes_in_one_place():
    q, f = reproduce.SIZES["quick"], reproduce.SIZES["full"]
    assert q.robustness_movements < f.robustness_movements
    assert q.handwriting_sets < f.handwriting_sets == 15  # the paper's 15 sets
    assert set(q.robustness_factors) == {0.0, 1.0, 3.0, 10.0}


def _parser():
    p = argparse.ArgumentParser(prog="armtraj")
    sub = p.add_subparsers(dest="command", required=True)
    add_reproduce(sub)
    return p


def test_cli_options_and_bad_out(tmp_path):
    p = _parser()
    args = p.parse_args(["reproduce", "--out", str(tmp_path / "x"), "--quick", "--no-progress"])
    assert args.quick and args.no_progress and callable(args.func)
    f = tmp_path / "file"
    f.write_text("x")
    bad = p.parse_args(["reproduce", "--out", str(f), "--no-progress"])
    with pytest.raises(InputError, match="--out"):
        bad.func(bad)
    with pytest.raises(InputError, match="parent directory"):
        run_reproduce(tmp_path / "missing" / "out", TINY, progress=False)
    with pytest.raises(SystemExit):
        p.parse_args(["reproduce"])  # --out is required


def test_figures_drawn_on_two_processes_are_the_same_bytes_as_drawn_here(run):
    """draw_figures shares the figures among processes; every PNG is the same as render_pngs's,
    and the same as the file the run wrote."""
    from armtraj.plotting.reproduce import figure_makers, render_pngs
    from armtraj.reproduce.pipeline import draw_figures

    out, res, _ = run
    here = render_pngs(res)
    there = draw_figures(res, workers=2)
    assert list(there) == list(here) == [f"{stem}.png" for stem in figure_makers(res)] == FIGURES
    assert all(there[k] == here[k] == (out / k).read_bytes() for k in FIGURES)


def test_render_pngs_names_an_unknown_figure(run):
    from armtraj.plotting.reproduce import render_pngs

    with pytest.raises(InputError, match="fig99"):
        render_pngs(run[1], stems=["fig1_ep_vs_K", "fig99"])
