"""armtraj.plotting: the via-point figure and the via-time convergence figure."""

import numpy as np
import pytest

import armtraj
from armtraj import InputError

pytest.importorskip("matplotlib")

from armtraj.plotting.solve import build_time_convergence_figure, build_via_figure, plot_time_convergence, plot_via

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
START, END, T = (-0.15, 0.35), (0.20, 0.40), 0.77
VIA = [(0.05, 0.48), (0.15, 0.46)]


@pytest.fixture(scope="module")
def given():
    return armtraj.solve_via("aj", START, END, T, VIA, via_times=[0.3, 0.55])


@pytest.fixture(scope="module")
def wada():
    return armtraj.solve_via(
        "aj", START, END, T, VIA[:1], via_times=[0.25], times="wada2004", time_options=armtraj.TimeOptions(beta=0.2)
    )


def test_via_figure_labels_and_title(given):
    fig = build_via_figure(given)
    ws, sp = fig.axes[:2]
    assert (ws.get_xlabel(), ws.get_ylabel()) == ("x (m), to the right", "y (m), forward")
    assert sp.get_ylabel() == "speed (m/s)" and fig.axes[3].get_xlabel() == "time (s)"
    title = fig._suptitle.get_text()
    for word in ("angle-jerk", "0.77 s", "rad^2/s^5", f"{given.cost:.5g}", "given", "2 via points"):
        assert word in title, word
    assert ws.get_aspect() == 1.0


def test_via_figure_marks_via_points_and_times(given):
    fig = build_via_figure(given)
    ws, sp = fig.axes[:2]
    (via_line,) = [ln for ln in ws.lines if ln.get_label() == "via points"]
    np.testing.assert_allclose(via_line.get_xydata(), VIA)
    numbers = sorted(t.get_text() for t in ws.texts)
    assert numbers == ["1", "2"]
    for name, p in (("start", START), ("end", END)):
        (ln,) = [ln for ln in ws.lines if ln.get_label() == name]
        np.testing.assert_allclose(ln.get_xydata()[0], p, atol=1e-12)
    # The arm at start and end: shoulder -> elbow -> hand with link lengths L1, L2.
    for name, p in (("start posture", START), ("end posture", END)):
        (ln,) = [ln for ln in ws.lines if ln.get_label() == name]
        xy = ln.get_xydata()
        np.testing.assert_allclose(xy[[0, -1]], [[0, 0], p], atol=1e-12)
        assert np.hypot(*xy[1]) == pytest.approx(given.arm.L1)
    vlines = [ln for ln in sp.lines if np.ptp(ln.get_xdata()) == 0 and len(ln.get_xdata()) == 2]
    assert sorted(float(ln.get_xdata()[0]) for ln in vlines) == pytest.approx([0.3, 0.55])
    # The speed curve passes through the trajectory's speed.
    speed = [ln for ln in sp.lines if ln.get_label() == "speed"][0]
    tt, vv = speed.get_xdata(), speed.get_ydata()
    np.testing.assert_allclose(vv, np.asarray(given.trajectory.speed(tt)).ravel(), rtol=1e-12, atol=1e-12)


def test_convergence_figure(wada):
    fig = build_time_convergence_figure(wada)
    ax_c, ax_s = fig.axes[:2]
    assert ax_c.get_xlabel() == ax_s.get_xlabel() == "iteration"
    assert "total cost" in ax_c.get_ylabel() and "rad^2/s^5" in ax_c.get_ylabel()
    assert "Δt'" in ax_s.get_ylabel() and "rad^2/s^6" in ax_s.get_ylabel()
    np.testing.assert_allclose(ax_c.lines[0].get_ydata(), wada.cost_history)
    np.testing.assert_allclose(ax_s.lines[0].get_ydata(), wada.dt_std_history)
    np.testing.assert_array_equal(ax_c.lines[0].get_xdata(), np.arange(len(wada.cost_history)))
    title = fig._suptitle.get_text()
    assert "wada2004" in title and "β = 0.2 s" in title and "converged" in title
    assert f"{wada.time_iterations} iterations" in title


def test_convergence_figure_sagittal_tc():
    r = armtraj.solve_via("tc", (0.3, -0.3), (0.35, 0.1), 0.8, [(0.45, -0.15)], via_times=[0.4], plane="sagittal")
    fig = build_via_figure(r)
    assert fig.axes[0].get_ylabel() == "z (m), up"
    assert "N^2" in fig._suptitle.get_text()
    fig = build_time_convergence_figure(r)  # given times: one point per history
    assert len(fig.axes[0].lines[0].get_ydata()) == 1
    assert "N^2" in fig.axes[0].get_ylabel() and "s^2" in fig.axes[1].get_ylabel()


@pytest.mark.parametrize("plot", [plot_via, plot_time_convergence])
def test_png_written_atomically(tmp_path, wada, plot):
    path = tmp_path / "fig.png"
    plot(wada, path)
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and 10_000 < len(data) < 400_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


@pytest.mark.parametrize("plot", [plot_via, plot_time_convergence])
def test_missing_directory(tmp_path, wada, plot):
    with pytest.raises(InputError, match="does not exist"):
        plot(wada, tmp_path / "nope" / "fig.png")


def test_failure_while_drawing_writes_nothing(tmp_path, wada, monkeypatch):
    from matplotlib.figure import Figure

    def boom(self, *a, **k):
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(Figure, "savefig", boom)
    for plot in (plot_via, plot_time_convergence):
        with pytest.raises(RuntimeError):
            plot(wada, tmp_path / "fig.png")
    assert list(tmp_path.iterdir()) == []
