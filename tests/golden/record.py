"""Golden outputs of a fixed set of calls, recorded before a restructuring and compared after it.

``python tests/golden/record.py`` writes ``tests/golden/golden.json``; ``tests/test_golden.py`` runs
the same calls (:func:`calls`) and compares costs, statuses, basis sizes, iteration counts and
sampled trajectories. Re-record only when a change is *meant* to change answers, and say so in the
commit message.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

import armtraj
from armtraj.analysis import compare as C
from armtraj.analysis import datasets
from armtraj.analysis import handwriting as hw

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDEN = os.path.join(HERE, "golden.json")

P0, P1 = (-0.15, 0.30), (0.20, 0.45)  # horizontal plane (m)
S0, S1 = (0.25, -0.20), (0.40, 0.10)  # sagittal plane (m)
COST = armtraj.SolverOptions(certificate="cost")


def _solve_fields(r) -> dict:
    d = {
        "cost": r.cost,
        "status": r.status,
        "basis_size": r.basis_size,
        "iterations": r.iterations,
        "viscosity_iterations": r.viscosity_iterations,
        "theta": np.asarray(r.theta)[::10],
        "torque": np.asarray(r.torque)[::10],
        "viscosity": np.asarray(r.viscosity),
        "trajectory": np.asarray(r.trajectory.derivatives(np.linspace(0.0, r.duration, 21), 2)),
    }
    for k in ("ep_residual_rel", "cost_change"):
        v = getattr(r, k)
        d[k] = None if v is None else float(v)
    if isinstance(r, armtraj.ViaResult):
        d.update(via_times=r.via_times, segment_costs=r.segment_costs, time_iterations=r.time_iterations)
    return d


def calls():
    """name -> zero-argument function returning a JSON-ready dict of the outputs compared."""
    out = {}
    for crit in ("hj", "aj", "tc", "ctc"):
        for plane, (a, b) in (("horizontal", (P0, P1)), ("sagittal", (S0, S1))):
            visc = ["gomi-osu", "table"] if crit == "ctc" else [None]
            for v in visc:
                for cert in ("residual", "cost"):
                    if crit in ("hj", "aj") and cert == "cost":
                        continue
                    opts = armtraj.SolverOptions(certificate=cert)
                    name = f"solve/{crit}/{plane}/{v}/{cert}"
                    out[name] = lambda crit=crit, plane=plane, a=a, b=b, v=v, opts=opts: _solve_fields(
                        armtraj.solve(crit, a, b, 0.6, plane=plane, viscosity=v, options=opts)
                    )
    out["solve/ctc/horizontal/table/cost-certify-false"] = lambda: _solve_fields(
        armtraj.solve(
            "ctc",
            P0,
            P1,
            0.6,
            viscosity="table",
            throw=False,
            options=armtraj.SolverOptions(certificate="cost", certify=False, basis_size=12),
        )
    )
    out["solve/tc/newton"] = lambda: _solve_fields(armtraj.solve("tc", P0, P1, 0.6, method="newton"))
    out["solve/tc/wada2001"] = lambda: _solve_fields(armtraj.solve("tc", P0, P1, 0.6, method="wada2001", throw=False))
    starts = np.array([[-0.15, 0.30], [-0.10, 0.35], [0.0, 0.30], [0.05, 0.50]])
    ends = np.array([[0.20, 0.45], [0.15, 0.30], [0.10, 0.55], [-0.15, 0.40]])
    durs = np.array([0.6, 0.5, 0.7, 0.45])
    for v in ("table", None):
        for cert in ("cost", "residual"):

            def many(v=v, cert=cert):
                res = armtraj.solve_many(
                    "ctc",
                    starts,
                    ends,
                    durs,
                    viscosity=v,
                    backend="serial",
                    options=armtraj.SolverOptions(certificate=cert),
                )
                return {str(k): _solve_fields(r) for k, r in enumerate(res)}

            out[f"solve_many/ctc/{v}/{cert}"] = many
    via = [(0.05, 0.48)]
    for crit in ("aj", "tc", "ctc"):
        for times in ("given", "wada2004", "optimal"):
            for cert in ("residual", "cost"):
                if crit == "aj" and cert == "cost":
                    continue
                out[f"solve_via/{crit}/{times}/{cert}"] = lambda crit=crit, times=times, cert=cert: _solve_fields(
                    armtraj.solve_via(
                        crit,
                        (-0.15, 0.35),
                        (0.20, 0.40),
                        0.77,
                        via,
                        via_times=[0.25],
                        times=times,
                        options=armtraj.SolverOptions(certificate=cert),
                        throw=False,
                    )
                )
    out["solve_via/ctc/3via/table/cost"] = lambda: _solve_fields(
        armtraj.solve_via(
            "ctc",
            (-0.15, 0.35),
            (0.20, 0.42),
            1.2,
            [(0.0, 0.45), (0.12, 0.30), (0.18, 0.40)],
            via_times=[0.3, 0.6, 0.9],
            viscosity="table",
            options=COST,
        )
    )

    def extract():
        rec = datasets.load_lasa("GShape")
        t, xy = hw.prepare_recording(rec)
        xy = hw.place_in_workspace(xy)[0]
        ex = armtraj.extract_via_points(t[::3], xy[::3], 0.006, segment="none")  # already segmented
        return {
            "count": ex.count,
            "via_times": ex.via_times,
            "max_error": ex.max_error,
            "rms_error": ex.rms_error,
            "solves": ex.solves,
            "result": _solve_fields(ex.result),
        }

    out["extract/lasa/GShape"] = extract

    def compare():
        recs, arms = C.synthetic_movements("CTC", 4, seed=3)
        an = C.analyse(recs, arms, workers=1)
        rows = C.movement_rows(an.movements)
        # by column: a column is compared on its own scale (a straight path's whole deviation is 0 to rounding)
        return {
            "movements": {k: [r[k] for r in rows] for k in rows[0]},
            "table3": C.table3(an.movements),
            "table4": C.table4(an.movements),
        }

    out["compare/synthetic/CTC"] = compare
    return out


def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else repr(float(x))
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def record(names=None) -> dict:
    c = calls()
    return {k: jsonable(f()) for k, f in c.items() if names is None or k in names}


if __name__ == "__main__":
    got = record(sys.argv[1:] or None)
    with open(GOLDEN, "w") as f:
        json.dump(got, f, indent=0, sort_keys=True)
    print(f"{len(got)} calls recorded in {GOLDEN}")
