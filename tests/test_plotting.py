"""armtraj.plotting: the summary figure of a solve (five panels)."""

import os
import sys

import numpy as np
import pytest

import armtraj
from armtraj import InputError

pytest.importorskip("matplotlib")

from armtraj.plotting.solve import build_figure, plot_result  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def hj():
    return armtraj.solve("hj", start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.6)


@pytest.fixture(scope="module")
def sagittal():
    return armtraj.solve("aj", start=(0.3, -0.3), end=(0.35, 0.1), duration=0.8, plane="sagittal")


def test_png_written(tmp_path, hj):
    path = tmp_path / "fig.png"
    plot_result(hj, path)
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert 10_000 < len(data) < 2_000_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]  # no temporary file left


def test_figure_content_horizontal(hj):
    fig = build_figure(hj)
    ws, sp, ang, tau, rate = fig.axes[:5]
    assert (ws.get_xlabel(), ws.get_ylabel()) == ("x (m), to the right", "y (m), forward")
    assert sp.get_ylabel() == "speed (m/s)"
    assert [a.get_ylabel() for a in (ang, tau, rate)] == ["joint angle (deg)", "torque (N·m)", "torque rate (N·m/s)"]
    # The bottom row carries the time axis label; the top row shares it.
    assert tau.get_xlabel() == rate.get_xlabel() == "time (s)"
    title = fig._suptitle.get_text()
    assert "hand-jerk" in title and "0.6 s" in title and "m^2/s^5" in title
    assert ws.get_aspect() == 1.0
    # The start posture ends at the start hand position and starts at the shoulder.
    start_arm = ws.lines[0]
    np.testing.assert_allclose(start_arm.get_xydata()[[0, -1]], [[0.0, 0.0], hj.hand[0]], atol=1e-12)
    # Its middle vertex is the elbow, L1 from the shoulder and L2 from the hand.
    elbow = start_arm.get_xydata()[1]
    assert np.hypot(*elbow) == pytest.approx(hj.arm.L1)
    assert np.hypot(*(hj.hand[0] - elbow)) == pytest.approx(hj.arm.L2)


def test_figure_content_sagittal(sagittal):
    fig = build_figure(sagittal)
    ws = fig.axes[0]
    assert ws.get_ylabel() == "z (m), up"
    for line, p in ((ws.lines[0], sagittal.hand[0]), (ws.lines[1], sagittal.hand[-1])):
        elbow = line.get_xydata()[1]
        assert np.hypot(*elbow) == pytest.approx(sagittal.arm.L1)
        assert np.hypot(*(p - elbow)) == pytest.approx(sagittal.arm.L2)


def test_missing_directory(tmp_path, hj):
    with pytest.raises(InputError, match="does not exist"):
        plot_result(hj, tmp_path / "nope" / "fig.png")


def test_failure_while_drawing_writes_nothing(tmp_path, hj, monkeypatch):
    from matplotlib.figure import Figure

    def boom(self, *a, **k):
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(Figure, "savefig", boom)
    with pytest.raises(RuntimeError):
        plot_result(hj, tmp_path / "fig.png")
    assert list(tmp_path.iterdir()) == []


def test_matplotlib_imported_lazily():
    # Importing armtraj (and its I/O) must not pull in matplotlib.
    import subprocess

    code = "import sys, armtraj, armtraj.io, armtraj.cli, armtraj.plotting; print('matplotlib' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**os.environ, "MPLBACKEND": ""}
    )
    assert out.stdout.strip() == "False"


def test_joint_panels_show_the_trajectory(hj):
    # The angle, torque and torque-rate curves are the trajectory's, in deg, N*m and N*m/s, at the plotted times.
    fig = build_figure(hj)
    ang, tau, rate = fig.axes[2:5]
    tt = ang.lines[0].get_xdata()
    assert tt[0] == 0.0 and tt[-1] == pytest.approx(hj.duration)
    np.testing.assert_allclose(
        np.column_stack([ln.get_ydata() for ln in ang.lines[:2]]), np.degrees(hj.trajectory.theta(tt)), rtol=1e-12
    )
    np.testing.assert_allclose(
        np.column_stack([ln.get_ydata() for ln in tau.lines[:2]]),
        hj.trajectory.torque(tt, B=hj.viscosity),
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        np.column_stack([ln.get_ydata() for ln in rate.lines[:2]]),
        hj.trajectory.torque_rate(tt, B=hj.viscosity),
        rtol=1e-12,
        atol=1e-12,
    )
    # At rest with zero acceleration at the start (horizontal plane, B = 0): the torques start at zero.
    np.testing.assert_allclose([ln.get_ydata()[0] for ln in tau.lines[:2]], 0.0, atol=1e-9)
    assert "B = 0" in tau.get_title()


def test_start_and_end_marked(hj):
    ws = build_figure(hj).axes[0]
    for name, p in (("start", hj.hand[0]), ("end", hj.hand[-1])):
        (ln,) = [ln for ln in ws.lines if ln.get_label() == name]
        np.testing.assert_allclose(ln.get_xydata()[0], p, atol=1e-12)
