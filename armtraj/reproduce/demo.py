"""The four criteria for one reaching movement: a figure and a JSON file (:func:`run`).

Solves minimum hand jerk, angle jerk, torque change and commanded torque
change (Gomi–Osu viscosity) for a 0.6 s horizontal-plane reach in front of
the body, evaluates every criterion's cost on every trajectory (each
trajectory is cheapest under its own criterion), and writes

* ``OUT/demo.png``: the four hand paths and speed profiles;
* ``OUT/demo.json``: per criterion the solver summary, the cross-cost
  table and the sampled trajectory.

``make demo`` runs ``armtraj reproduce --quick`` (:mod:`armtraj.reproduce.compute`),
not this module; call ``armtraj.reproduce.demo.run(Path("out"))`` from Python.
"""

from __future__ import annotations

from pathlib import Path

from armtraj._solvers.point_to_point import solve
from armtraj.io.results import json_text, write_files
from armtraj.plotting._figure import png_bytes
from armtraj.plotting.solve import build_comparison_figure

__all__ = ["run", "START", "END", "DURATION", "CRITERIA"]

START, END, DURATION = (-0.15, 0.30), (0.20, 0.45), 0.6
CRITERIA = ("hand-jerk", "angle-jerk", "torque-change", "commanded-torque-change")


def run(out: Path) -> dict:
    """Solve the four criteria, write ``out/demo.png`` and ``out/demo.json``; return the JSON document.

    Parameters
    ----------
    out : path-like
        Output directory, created if missing.

    Returns
    -------
    dict
        ``movement``, ``cross_costs`` (``table[trajectory criterion][cost
        criterion]``, the commanded-torque-change cost at the Gomi–Osu B of
        its own solution) and ``results`` (``SolveResult.to_dict()`` per
        criterion).
    """
    out = Path(out)
    results = [solve(c, START, END, DURATION) for c in CRITERIA]
    B = results[-1].viscosity
    table = {r.criterion: {c: r.trajectory.cost(c, viscosity=B) for c in CRITERIA} for r in results}
    doc = {
        "movement": {"start_m": START, "end_m": END, "duration_s": DURATION, "plane": "horizontal", "arm": "wada2004"},
        "cross_costs": {
            "rows": "trajectory of criterion",
            "columns": "cost evaluated",
            "viscosity_for_ctc_N_m_s_per_rad": B.tolist(),
            "table": table,
        },
        "results": [r.to_dict() for r in results],
    }
    fig = build_comparison_figure(results, title=f"four criteria, {DURATION:g} s reach (horizontal plane)")
    out.mkdir(parents=True, exist_ok=True)
    write_files({out / "demo.json": json_text(doc), out / "demo.png": png_bytes(fig)}, name="out")
    return doc
