"""Figure regression checks: every format opens, panels and labels are there, ax=/fig= compose, dpi reaches
the file, bad extensions and dpi give one-line errors, legends stay off the data, log axes are labelled,
titles are not clipped, the whole-deviation panels share their axes."""

import io
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import pytest

import armtraj
from armtraj import InputError

pytest.importorskip("matplotlib")

from PIL import Image  # noqa: E402  (installed with matplotlib)

from armtraj._errors import MissingDependencyError  # noqa: E402
from armtraj.cli.app import main  # noqa: E402
from armtraj.plotting import _figure as F  # noqa: E402
from armtraj.plotting import reproduce as R  # noqa: E402
from armtraj.plotting.compare import build_whole_deviation_figure  # noqa: E402
from armtraj.plotting.solve import (
    build_figure,
    build_time_convergence_figure,
    build_via_figure,  # noqa: E402
    joint_angles_panel,
    plot_result,
    plot_via,
    torque_panel,
    workspace_panel,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
POS = ["--start", "-0.1,0.35", "--end", "0.2,0.45", "--duration", "0.6"]


@pytest.fixture(scope="module")
def hj():
    return armtraj.solve("hj", start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.6)


@pytest.fixture(scope="module")
def via():
    return armtraj.solve_via("aj", (-0.15, 0.35), (0.20, 0.40), 0.77, [(0.05, 0.48)], via_times=[0.3])


def _check_file(data: bytes, fmt: str) -> None:
    if fmt == "png":
        assert data[:8] == PNG_MAGIC
        Image.open(io.BytesIO(data)).verify()
    elif fmt == "pdf":
        assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
        assert b"/Type /Page" in data
    else:
        root = ET.fromstring(data)
        assert root.tag.endswith("svg")
        assert len(list(root.iter())) > 100  # a drawing, not an empty document


# -- formats, dpi, errors -------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["png", "pdf", "svg"])
def test_every_format_opens(tmp_path, hj, fmt):
    path = tmp_path / f"fig.{fmt.upper() if fmt == 'pdf' else fmt}"  # the extension is case-insensitive
    plot_result(hj, path)
    _check_file(path.read_bytes(), fmt)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_same_figure_same_bytes():
    # No creation date in the metadata: reproducible files.
    for fmt in ("pdf", "svg"):
        assert F.figure_bytes(R.fig7(_fig7_data()), fmt) == F.figure_bytes(R.fig7(_fig7_data()), fmt)


def test_dpi_reaches_the_png(hj):
    fig = build_figure(hj)
    w, h = fig.get_size_inches()
    for dpi in (40, 120):
        im = Image.open(io.BytesIO(F.figure_bytes(fig, "png", dpi)))
        assert im.size == (round(w * dpi), round(h * dpi))
        assert im.info["dpi"] == pytest.approx((dpi, dpi), abs=0.05)
    im = Image.open(io.BytesIO(F.figure_bytes(fig, "png")))
    assert im.info["dpi"] == pytest.approx((F.DEFAULT_DPI, F.DEFAULT_DPI), abs=0.05)


def test_cli_writes_pdf_svg_and_dpi(tmp_path, capsys):
    pdf, svg, png = tmp_path / "s.pdf", tmp_path / "s.svg", tmp_path / "s.png"
    assert main(["solve", "--criterion", "hj", *POS, "--plot", str(pdf)]) == 0
    _check_file(pdf.read_bytes(), "pdf")
    assert (
        main(
            [
                "via",
                "--criterion",
                "aj",
                "--start",
                "-0.15,0.35",
                "--end",
                "0.2,0.4",
                "--duration",
                "0.77",
                "--via",
                "0.05,0.48@0.3",
                "--plot",
                str(svg),
                "--convergence-plot",
                str(png),
                "--dpi",
                "50",
            ]
        )
        == 0
    )
    _check_file(svg.read_bytes(), "svg")
    im = Image.open(png)
    assert im.info["dpi"] == pytest.approx((50, 50), abs=0.05) and im.size == (500, 220)
    capsys.readouterr()


def test_compare_dpi_reaches_its_pngs_and_is_refused_without_figures(tmp_path, capsys):
    movements, arms = armtraj.data.path("movements.csv"), armtraj.data.path("arms.toml")
    base = ["compare", str(movements), "--arms", str(arms), "--criteria", "hj", "--workers", "1", "--no-progress"]
    assert main([*base, "--out", str(tmp_path / "a"), "--dpi", "40", "--max-paths", "2"]) == 0
    for name in ("paths.png", "whole_deviation.png"):
        assert Image.open(tmp_path / "a" / name).info["dpi"] == pytest.approx((40, 40), abs=0.05)
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "b"), "--dpi", "40", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["armtraj: error: --dpi: no figure is written with --no-plots"] and not (tmp_path / "b").exists()
    assert main([*base, "--out", str(tmp_path / "c"), "--dpi", "0"]) == 2
    assert "--dpi:" in capsys.readouterr().err and not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--plot", "FIG.gif"], ["--plot:", "'.gif'", ".png, .pdf or .svg"]),
        (["--plot", "FIG"], ["--plot:", "no extension", ".png, .pdf or .svg"]),
        (["--plot", "FIG.png", "--dpi", "0"], ["--dpi:", "from 20 to 1200", "got 0"]),
        (["--plot", "FIG.png", "--dpi", "5e3"], ["--dpi:", "got 5000"]),
        (["--plot", "FIG.png", "--dpi", "nan"], ["--dpi:", "got nan"]),
        (["--plot", "FIG.png", "--dpi", "many"], ["--dpi:", "got 'many'"]),
        (["--dpi", "300"], ["--dpi:", "only with a figure file"]),
    ],
)
def test_bad_extension_or_dpi_one_line(tmp_path, capsys, extra, words):
    extra = [e.replace("FIG", str(tmp_path / "fig")) for e in extra]
    assert main(["solve", "--criterion", "hj", *POS, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert list(tmp_path.iterdir()) == []


def test_library_errors(tmp_path, hj):
    with pytest.raises(InputError, match=r"path: .*'\.jpg'; expected a figure file name ending in \.png, \.pdf"):
        plot_result(hj, tmp_path / "f.jpg")
    for bad, shown in ((0, "got 0"), (1e9, "got 1e\\+09"), (True, "got True"), ("x", "got 'x'")):
        with pytest.raises(InputError, match=f"dpi: expected a number of dots per inch from 20 to 1200, {shown}"):
            plot_via(hj, tmp_path / "f.png", dpi=bad)
    assert list(tmp_path.iterdir()) == []
    assert F.check_dpi("300") == 300.0


def test_missing_matplotlib_is_an_import_error(monkeypatch, tmp_path, capsys):
    import armtraj._errors as E

    real = E.importlib.util.find_spec
    monkeypatch.setattr(E.importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name))
    with pytest.raises(ImportError, match=r"pip install 'armtraj\[plot\]'") as info:
        F.require_matplotlib()
    assert isinstance(info.value, MissingDependencyError) and isinstance(info.value, InputError)
    assert main(["solve", "--criterion", "hj", *POS, "--plot", str(tmp_path / "f.png")]) == 2
    assert capsys.readouterr().err.startswith("armtraj: error: --plot: plotting needs matplotlib")


# -- panels -----------------------------------------------------------------------------------


def test_via_figure_panels(via):
    fig = build_via_figure(via)
    assert len(fig.axes) == 6 and not fig.axes[5].axison  # five panels and the legend/caption strip
    assert [a.get_ylabel() for a in fig.axes[1:5]] == [
        "speed (m/s)",
        "joint angle (deg)",
        "torque (N·m)",
        "torque rate (N·m/s)",
    ]
    for a in fig.axes[1:5]:  # the via time on every time panel
        xs = [ln.get_xdata()[0] for ln in a.lines if len(ln.get_xdata()) == 2 and np.ptp(ln.get_xdata()) == 0]
        assert xs == pytest.approx([0.3])
    (via_line,) = [ln for ln in fig.axes[0].lines if ln.get_label() == "via points"]
    np.testing.assert_allclose(via_line.get_xydata(), [(0.05, 0.48)])
    legend = fig.axes[5].get_legend()
    labels = [t.get_text() for t in legend.get_texts()]
    for lab in ("start", "end", "via points", "via times", "shoulder joint (θ₁, τ₁)", "elbow joint (θ₂, τ₂)"):
        assert lab in labels
    caption = fig.axes[5].texts[0].get_text()
    assert "Eq. (7)" in caption and "B = 0" in caption


def test_convergence_figure_panels(via):
    fig = build_time_convergence_figure(via)
    assert len(fig.axes) == 2
    assert "total cost" in fig.axes[0].get_ylabel() and "Δt'" in fig.axes[1].get_ylabel()


# -- composition ------------------------------------------------------------------------------


def test_fig_and_ax_compose(hj, via):
    root = F.blank_figure(26, 8)
    left, right = root.subfigures(1, 2)
    assert build_figure(hj, fig=left) is left
    assert build_via_figure(via, fig=right) is right
    assert len(left.axes) == 6 and len(right.axes) == 6
    _check_file(F.png_bytes(left, dpi=30), "png")  # a SubFigure is saved through its Figure
    fig = F.blank_figure(8, 3)
    a, b = fig.subplots(1, 2)
    assert workspace_panel(hj, ax=a) is a and joint_angles_panel(hj, ax=b) is b
    assert a.get_ylabel() == "y (m), forward" and b.get_ylabel() == "joint angle (deg)"
    assert torque_panel(hj).get_ylabel() == "torque (N·m)"  # without ax: a figure of its own
    ax = F.blank_figure(6, 4).subplots()
    assert R.fig4(_fig4_data(), ax=ax) is ax.figure and ax.get_yscale() == "log"


def test_fig_and_ax_checked(hj):
    fig = F.blank_figure(4, 4)
    fig.subplots()
    with pytest.raises(InputError, match="fig: expected an empty Figure or SubFigure, got one with 1 axes"):
        build_figure(hj, fig=fig)
    with pytest.raises(InputError, match="fig: expected a matplotlib Figure or SubFigure, got str"):
        build_via_figure(hj, fig="figure")
    with pytest.raises(InputError, match="ax: expected a matplotlib Axes, got Figure"):
        workspace_panel(hj, ax=F.blank_figure(2, 2))


# -- layout: legends, log ticks, titles, shared axes ------------------------------------------


def _legend_overlaps(fig) -> list:
    """(legend owner, axes, label) of every data vertex drawn inside a legend's box."""
    fig.canvas.draw()
    out = []
    legends = [(a, a.get_legend()) for a in fig.axes if a.get_legend() is not None] + [(None, lg) for lg in fig.legends]
    for owner, lg in legends:
        box = lg.get_window_extent()
        for a in fig.axes:
            for ln in a.lines:
                xy = a.transData.transform(np.asarray(ln.get_xydata(), float))
                inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
                if np.any(inside):
                    out.append((owner, a, ln.get_label()))
    return out


def test_legends_do_not_cover_data(hj, via):
    for fig in (
        build_figure(hj),
        build_via_figure(via),
        R.fig7(_fig7_data()),
        R.fig4(_fig4_data()),
        build_whole_deviation_figure(*_wd_data()),
    ):
        assert _legend_overlaps(fig) == []


def _labels(ax):
    ax.figure.canvas.draw()
    lo, hi = ax.get_ylim()
    ticks = [
        (t, lab.get_text())
        for which in (False, True)
        for t, lab in zip(ax.yaxis.get_ticklocs(minor=which), ax.get_yticklabels(minor=which), strict=False)
    ]
    return [txt for t, txt in ticks if lo <= t <= hi and txt]


@pytest.mark.parametrize("lo, hi", [(55.0, 420.0), (55.0, 62.0), (1e-14, 1.0), (0.9, 30.0), (2.0, 9.0)])
def test_log_axes_have_three_labels(lo, hi):
    ax = F.blank_figure(5, 3).subplots()
    ax.plot([0, 1], [lo, hi])
    ax.set_yscale("log")
    F.log_ticks(ax)
    labels = _labels(ax)
    assert 3 <= len(labels) <= 12, labels


def test_log_axes_of_the_figures_have_three_labels():
    for fig in (R.fig7(_fig7_data()), R.fig4(_fig4_data())):
        for ax in fig.axes:
            if ax.get_yscale() == "log":
                assert len(_labels(ax)) >= 3


def _wada(**kw):
    d = dict(
        criterion="commanded-torque-change",
        duration=0.77,
        cost=55.917,
        via_times=np.array([0.34916]),
        cost_history=[163.8, 69.3, 58.6, 65.3, 57.2, 63.9, 56.6],
        dt_std_history=[420, 84, 70, 70, 62, 64, 59],
        time_iterations=24,
        time_converged=False,
        times_method="wada2004",
        request={"time_options": armtraj.TimeOptions(beta=0.65)},
    )
    d.update(kw)
    return SimpleNamespace(**d)


def test_convergence_title_not_clipped():
    fig = build_time_convergence_figure(_wada())
    fig.canvas.draw()
    box, page = fig._suptitle.get_window_extent(), fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1
    text = fig._suptitle.get_text()
    assert "β = 0.65 s" in text and "NOT converged" in text and "0.3492" in text
    assert _labels(fig.axes[1]) and len(_labels(fig.axes[1])) >= 3


def test_whole_deviation_panels_share_axes():
    fig = build_whole_deviation_figure(*_wd_data())
    a, b = fig.axes[:2]
    assert a.get_ylim() == b.get_ylim() and a.get_xlim() == b.get_xlim()
    assert a.get_shared_y_axes().joined(a, b)
    # AJ's predictions (up to 0.004 m^2 = 40 cm^2) set the common range; HJ's (1e-5 of them) alone would not.
    top = max(m.predictions["AJ"]["wd"] for m in _wd_data()[0]) * 1e4
    assert top > 5.0 and a.get_ylim()[1] >= top


def test_fig4_caption_counts_the_bands():
    d = _fig4_data()
    text = R.fig4_caption(d)
    assert "the 5 of 21 sample times" in text and "mesh node" in text
    flat = dict(d, newton=(np.full((21, 2), 1e-4)).tolist())
    assert "sample times" not in R.fig4_caption(flat)


# -- small synthetic inputs (no solves) -------------------------------------------------------


def _fig4_data():
    s = np.linspace(0, 1, 21)
    newt = np.full((21, 2), 1e-4) * (1 + s[:, None])
    newt[::5] = 1e-12  # five samples on mesh nodes
    return {"movement": "A", "s": s.tolist(), "ours": np.full((21, 2), 1e-6).tolist(), "newton": newt.tolist()}


def _fig7_data():
    runs = [
        {"key": "initial", "label": "initial", "converged": True, "cost_history": [163.8], "dt_std_history": [420.0]},
        {
            "key": "wada065",
            "label": "wada2004, β = 0.65 s",
            "converged": False,
            "cost_history": [163.8, 69.3, 58.6, 65.3, 57.2, 63.9],
            "dt_std_history": [420, 84, 70, 70, 62, 64],
        },
        {
            "key": "optimal",
            "label": "optimal",
            "converged": True,
            "cost_history": [163.8, 53.6, 51.5],
            "dt_std_history": [420, 14.8, 13.3],
        },
    ]
    return {"runs": runs}


def _wd_data():
    rng = np.random.default_rng(3)
    wd = rng.uniform(-0.004, 0.004, 8)
    ms = [
        SimpleNamespace(
            subject="S1" if k < 4 else "S2", wd_measured=w, predictions={"HJ": {"wd": 1e-5 * w}, "AJ": {"wd": w}}
        )
        for k, w in enumerate(wd)
    ]
    rows = [
        {"subject": s, "criterion": c, "slope": sl, "intercept": 0.0, "r": 0.9}
        for s in ("S1", "S2")
        for c, sl in (("HJ", 0.0), ("AJ", 1.0))
    ]
    return ms, rows
