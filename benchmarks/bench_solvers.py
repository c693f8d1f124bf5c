"""armtraj against CasADi/IPOPT direct collocation and SciPy's solve_bvp, side by side.

In one run and on the same cases (TC and CTC with constant viscosity, both
planes, point-to-point, and CTC through 5 and 20 via points), the median and
spread of the wall time per solve at matched accuracy: every solver's cost
is compared with a converged reference (armtraj's certified solution, itself
cross-checked against CasADi in the tests), and for CasADi the mesh is the
coarsest of 10, 20, 40, 80, 160 intervals (degree-5 Gauss–Legendre
collocation) whose cost is within 1e-8 relative of it; the problem is built
once and re-solved. solve_bvp is the Newton-like baseline
(``armtraj.baselines.newton_like``), point-to-point only. armtraj runs its
default (certified, automatic K) and, for speed at matched accuracy, the
Galerkin–Newton optimum certified by the cost (``certificate="cost"``), alone
and per movement in a stacked batch of 1,000, and at K = 16 without any
certificate.

    python benchmarks/bench_solvers.py [--repeat 7] [--json out/bench_solvers.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

import armtraj

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import floor  # noqa: E402  (benchmarks/floor.py)

ARM = armtraj.Arm()
ARM_DICT = {k: getattr(ARM, k) for k in ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")}
MESHES = (10, 20, 40, 80, 160)
BATCH = 1000


def via_sequence(n_via, T=4.0):
    s = np.linspace(0, 1, n_via + 2)
    pts = np.stack([-0.12 + 0.24 * s + 0.04 * np.sin(6 * np.pi * s), 0.40 + 0.05 * np.cos(6 * np.pi * s)], -1)
    th = armtraj.inverse_kinematics(ARM, pts)
    return th[0], th[-1], th[1:-1], np.linspace(0, T, n_via + 2)[1:-1], T


def cases():
    z = np.zeros((2, 2))
    out = []
    for crit, B in (("tc", z), ("ctc", ARM.B)):
        out.append(
            dict(
                name=f"{crit} horizontal p2p",
                crit=crit,
                plane="horizontal",
                B=B,
                ths=np.radians([20, 100]),
                thf=np.radians([80, 40]),
                T=0.5,
                vth=(),
                vt=(),
            )
        )
        out.append(
            dict(
                name=f"{crit} sagittal p2p",
                crit=crit,
                plane="sagittal",
                B=B,
                ths=np.radians([10, 90]),
                thf=np.radians([60, 60]),
                T=0.8,
                vth=(),
                vt=(),
            )
        )
    for n in (5, 20):
        ths, thf, vth, vt, T = via_sequence(n)
        out.append(
            dict(
                name=f"ctc horizontal {n} via",
                crit="ctc",
                plane="horizontal",
                B=ARM.B,
                ths=ths,
                thf=thf,
                T=T,
                vth=vth,
                vt=vt,
            )
        )
    return out


def timed(fn, repeat):
    fn()
    ts = []
    r = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = fn()
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts)
    return float(np.median(ts)), float(np.percentile(ts, 25)), float(np.percentile(ts, 75)), r


def armtraj_solver(c, method, options=None):
    visc = c["B"] if c["crit"] == "ctc" else None
    kw = dict(plane=c["plane"], viscosity=visc, method=method, samples=2, options=options, throw=options is None)
    if len(c["vt"]):
        return lambda: armtraj.solve_via(
            c["crit"],
            start_angles=c["ths"],
            end_angles=c["thf"],
            duration=c["T"],
            via_angles=c["vth"],
            via_times=c["vt"],
            **kw,
        )
    return lambda: armtraj.solve(c["crit"], start_angles=c["ths"], end_angles=c["thf"], duration=c["T"], **kw)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    import casadi_reference as cr
    from armtraj.baselines import newton_like

    rows = []
    gflops = floor.machine_gflops()
    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"{gflops:.1f} GFLOP/s (one-thread BLAS dgemm)"
    )
    print(f"{'case':24s} {'solver':22s} {'median ms':>10s} {'IQR ms':>16s} {'rel. cost error':>15s} {'x armtraj':>9s}")
    for c in cases():
        ref = armtraj_solver(c, "galerkin")().cost
        base = None
        entries = []
        methods = ["galerkin"] if len(c["vt"]) else ["galerkin", "newton", "wada2001"]
        for m in methods:
            med, q1, q3, r = timed(armtraj_solver(c, m), a.repeat)
            entries.append((f"armtraj {m}", med, q1, q3, abs(r.cost - ref) / ref, r.converged, {}))
            if m == "galerkin":
                base = med
        if not len(c["vt"]):
            # the same default solve with the core's Python loops (before they were compiled), and the
            # arithmetic floor of its work at this machine's measured rate
            with floor.python_loops():
                med, q1, q3, r = timed(armtraj_solver(c, "galerkin"), a.repeat)
            entries.append(("armtraj Python loops", med, q1, q3, abs(r.cost - ref) / ref, r.converged, {}))
            flops = floor.count_flops(armtraj_solver(c, "galerkin"))
            t_floor = flops / (gflops * 1e9)
            entries.append(
                ("arithmetic floor", t_floor, t_floor, t_floor, 0.0, True, {"flops": flops, "gflops": gflops})
            )
        # the cost certificate (SolverOptions(certificate="cost")): one solve, and per movement in a
        # stacked batch of BATCH movements (point-to-point)
        cost_opts = armtraj.SolverOptions(certificate="cost")
        med, q1, q3, r = timed(armtraj_solver(c, "galerkin", cost_opts), a.repeat)
        entries.append(
            ("armtraj cost-certified", med, q1, q3, abs(r.cost - ref) / ref, r.converged, {"basis_size": r.basis_size})
        )
        cost_med = med
        batch_med = None
        if not len(c["vt"]):
            n = BATCH
            kw = dict(
                viscosity=c["B"] if c["crit"] == "ctc" else None,
                plane=c["plane"],
                options=cost_opts,
                samples=2,
                backend="serial",
            )

            def go(c=c, n=n, kw=kw):
                return armtraj.solve_many(
                    c["crit"],
                    start_angles=np.tile(c["ths"], (n, 1)),
                    end_angles=np.tile(c["thf"], (n, 1)),
                    durations=c["T"],
                    **kw,
                )

            med, q1, q3, rs = timed(go, max(3, a.repeat // 2))
            batch_med = med / n
            entries.append(
                (
                    f"armtraj batch/{n}",
                    med / n,
                    q1 / n,
                    q3 / n,
                    abs(rs[0].cost - ref) / ref,
                    all(x.converged for x in rs),
                    {"batch": n},
                )
            )
        # the Galerkin-Newton optimum alone, at a fixed K, without any certificate
        fast = armtraj.SolverOptions(basis_size=16, certify=False)
        med, q1, q3, r = timed(armtraj_solver(c, "galerkin", fast), a.repeat)
        entries.append(("armtraj K=16 uncertified", med, q1, q3, abs(r.cost - ref) / ref, True, {}))
        # CasADi: the coarsest mesh within 1e-8
        chosen = None
        for N in MESHES:
            prob = cr.ReferenceTC(n_intervals=N, degree=5, n_via=len(c["vt"]), sagittal=c["plane"] == "sagittal")
            out = prob.solve(ARM_DICT, c["B"], c["ths"], c["thf"], c["T"], via_times=c["vt"], via_thetas=c["vth"])
            if out["success"] and abs(out["cost"] - ref) / ref <= 1e-8:
                chosen = (N, prob)
                break
        if chosen is None:
            N, prob = MESHES[-1], prob
        else:
            N, prob = chosen
        med, q1, q3, out = timed(
            lambda: prob.solve(ARM_DICT, c["B"], c["ths"], c["thf"], c["T"], via_times=c["vt"], via_thetas=c["vth"]),
            a.repeat,
        )
        entries.append(
            (
                f"casadi/ipopt N={N}",
                med,
                q1,
                q3,
                abs(out["cost"] - ref) / ref,
                bool(out["success"]),
                {"n_intervals": N, "met_1e-8": chosen is not None},
            )
        )
        if not len(c["vt"]):
            med, q1, q3, r = timed(
                lambda: newton_like(ARM, c["plane"], c["ths"], c["thf"], c["T"], c["B"]), max(3, a.repeat // 2)
            )
            err = abs(r.cost - ref) / ref if r.converged else float("nan")
            entries.append(("scipy solve_bvp", med, q1, q3, err, bool(r.converged), {"status": r.status}))
        casadi_med = next(e[1] for e in entries if e[0].startswith("casadi"))
        speed = f"CasADi/armtraj: {casadi_med / cost_med:.1f}x one solve (cost-certified)"
        if batch_med is not None:
            speed += f", {casadi_med / batch_med:.0f}x per movement in a batch"
        for name, med, q1, q3, err, ok, extra in entries:
            ratio = med / base
            rows.append(
                dict(
                    case=c["name"],
                    solver=name,
                    median_s=med,
                    q1_s=q1,
                    q3_s=q3,
                    rel_cost_error=err,
                    converged=ok,
                    ratio_to_armtraj=ratio,
                    **extra,
                )
            )
            print(
                f"{c['name']:24s} {name:22s} {med * 1e3:10.2f} {q1 * 1e3:7.2f}-{q3 * 1e3:7.2f} "
                f"{err:15.2e} {ratio:9.2f}{'' if ok else '  (not converged)'}"
            )
        print(f"{'':24s} {speed}")
        rows.append(
            dict(
                case=c["name"],
                solver="speedup",
                casadi_over_cost_certified=casadi_med / cost_med,
                casadi_over_batch=None if batch_med is None else casadi_med / batch_med,
            )
        )
    if a.json:
        machine = dict(
            python=platform.python_version(),
            machine=platform.machine(),
            cores=os.cpu_count(),
            numpy=np.__version__,
            gflops=gflops,
        )
        with open(a.json, "w") as fh:
            json.dump(dict(machine=machine, rows=rows), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
