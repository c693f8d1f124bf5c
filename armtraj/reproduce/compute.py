r"""Regenerate the figures and tables of the two papers with armtraj's own code.

From Wada et al. (2001), *minimum commanded torque change*: Fig. 1 (|E|max
against the basis size K for four movements A–D), Fig. 2 (|E|max against the
iteration of the paper's method), Fig. 3 (horizontal-plane CTC movements across
the workspace), Fig. 4 (|E₁|, |E₂| along movement A, ours against the
Newton-like method), Table 2 (cost by method, both planes, '–' where a method
fails) and a robustness table (share of converged solves per method over a grid
of movements × viscosities). From Wada & Kawato (2004): Figs. 5–7 (the
one-via-point movement) and the handwriting figures on a LASA shape.

:func:`run` does the computations and returns plain data (dicts, lists,
floats; the sampled curves as lists) that :mod:`armtraj.plotting.reproduce`
turns into figures and :func:`report_markdown` into a report. Nothing is
printed; progress goes to a callback (or a tqdm bar with ``progress=True``).
How much is computed is set by a :class:`Size`; :data:`SIZES` holds ``quick``
and ``full`` (the only place the sizes are written down), and tests shrink
them with :func:`dataclasses.replace`.

Units are SI (docs/conventions.md). Costs ½∫Σ(dτᵢ/dt)² dt in N²·m²/s; Euler–Poisson
residuals in N²·m²/(s²·rad).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
from tqdm import tqdm

from armtraj._errors import InputError
from armtraj._model.arm import Arm
from armtraj._model.kinematics import inverse_kinematics
from armtraj._parallel import map_chunks, single_thread_blas
from armtraj._solvers.core import solve_fixed_B
from armtraj._solvers.kernels.collocation import ep_residual
from armtraj._solvers.options import SolverOptions, TimeOptions
from armtraj._solvers.batch import solve_many
from armtraj._solvers.point_to_point import solve
from armtraj._solvers.problem import Problem
from armtraj._solvers.via import solve_via
from armtraj.analysis import datasets
from armtraj.analysis.handwriting import handwriting_experiment, place_in_workspace, prepare_recording
from armtraj.analysis.recordings import Recording
from armtraj.baselines import euler_poisson_along, firm, newton_like, steepest_descent

__all__ = [
    "Size",
    "SIZES",
    "run",
    "work_units",
    "report_markdown",
    "MOVEMENTS_A_D",
    "TABLE2_CASES",
    "OURS_LE_TOL",
    "METHOD_LABELS",
]

#: A baseline whose cost is below ours by at most this relative amount counts as equal: the
#: Newton-like cost is evaluated on solve_bvp's interpolant, whose θ…θ‴ match the derivatives of θ
#: only to collocation accuracy (docs/baselines.md: up to ~1e-8 below ours).
OURS_LE_TOL = 1e-7

METHOD_LABELS = {
    "ours-galerkin": "ours (galerkin)",
    "ours-wada2001": "ours (wada2001)",
    "newton-like": "Newton-like",
    "steepest-descent": "steepest descent",
    "firm": "FIRM",
}


@dataclass(frozen=True)
class Size:
    """How much :func:`run` computes (see :data:`SIZES`).

    Attributes
    ----------
    name : str
    fig1_K : tuple of int
        Basis sizes K of Fig. 1.
    fig1_methods : tuple of str
        ``galerkin`` and/or ``wada2001``.
    fig2_K, fig2_iterations : int
        K of Fig. 2 and the number of iterations drawn (the paper: 100).
    fig3_movements : int
        How many of the workspace movements of Fig. 3 (at most 12; the first four are A–D).
    table2_firm : bool
        Run FIRM in Table 2 (3–5 s per case).
    firm_n_grid : int
        FIRM's torque grid (intervals).
    newton_max_nodes : int
        solve_bvp's mesh limit for the Newton-like method (Table 2, robustness, Figs. 3–4).
    robustness_movements : int
        Random movements of the robustness table (each solved at every factor).
    robustness_factors : tuple of float
        Viscosity factors × Table 1 (0 is the torque-change criterion).
    robustness_methods : tuple of str
        Keys of :data:`METHOD_LABELS`.
    via_betas : tuple of float
        β (s) of the paper's via-time iteration in Figs. 5–7 (0.65 is the paper's).
    handwriting_sets : int
        Random via-time sets of the handwriting experiment (0 skips it; the paper: 15).
    handwriting_shape : str
        LASA shape.
    workers : int or None
        Processes for the robustness grid's one-by-one solves and the handwriting sets (None: the
        machine's cores; 1: all in this process).
    """

    name: str
    fig1_K: tuple
    fig1_methods: tuple
    fig2_K: int
    fig2_iterations: int
    fig3_movements: int
    table2_firm: bool
    firm_n_grid: int
    newton_max_nodes: int
    robustness_movements: int
    robustness_factors: tuple
    robustness_methods: tuple
    via_betas: tuple
    handwriting_sets: int
    handwriting_shape: str = "GShape"
    workers: int | None = None
    seed: int = 0


#: The sizes of ``armtraj reproduce --quick`` and of the full run: the only place they are set.
#: ``--quick`` keeps every figure and table but makes the two costly parts small: the robustness
#: grid is the first two random movements (one per plane; they show what the full grid shows: ours
#: (galerkin) converges on all, ours (wada2001) fails without viscosity, the Newton-like method at
#: ten times Table 1, steepest descent stops above ours), and FIRM in Table 2 runs on a 40-interval
#: torque grid (the same verdicts as on 100: above ours on movement 1, compensation-failed on 2;
#: its cost gap to ours is larger, 6.0e-3 and 2.7e-3 instead of 9.6e-4 and 4.3e-4).
SIZES = {
    "quick": Size(
        name="quick",
        fig1_K=tuple(range(8, 65, 8)),
        fig1_methods=("galerkin", "wada2001"),
        fig2_K=50,
        fig2_iterations=50,
        fig3_movements=8,
        table2_firm=True,
        firm_n_grid=40,
        newton_max_nodes=1000,
        robustness_movements=2,
        robustness_factors=(0.0, 1.0, 3.0, 10.0),
        robustness_methods=("ours-galerkin", "ours-wada2001", "newton-like", "steepest-descent"),
        via_betas=(0.65, 0.2),
        handwriting_sets=3,
    ),
    "full": Size(
        name="full",
        fig1_K=tuple(range(8, 81, 4)),
        fig1_methods=("galerkin", "wada2001"),
        fig2_K=50,
        fig2_iterations=100,
        fig3_movements=12,
        table2_firm=True,
        firm_n_grid=100,
        newton_max_nodes=1000,
        robustness_movements=80,
        robustness_factors=(0.0, 1.0, 3.0, 10.0),
        robustness_methods=("ours-galerkin", "ours-wada2001", "newton-like", "steepest-descent"),
        via_betas=(0.65, 0.2, 0.12),
        handwriting_sets=15,
    ),
}

# Horizontal-plane CTC movements (hand positions m, duration s). The first four are A–D of
# Figs. 1, 2 and 4; Fig. 3 draws the first ``fig3_movements``.
WORKSPACE_MOVEMENTS = [
    ("A", (-0.15, 0.30), (0.20, 0.45), 0.60),
    ("B", (0.25, 0.30), (-0.10, 0.50), 0.70),
    ("C", (-0.20, 0.45), (0.15, 0.25), 0.65),
    ("D", (0.00, 0.25), (0.05, 0.55), 0.55),
    ("E", (-0.25, 0.35), (0.25, 0.35), 0.80),
    ("F", (0.15, 0.55), (-0.15, 0.55), 0.60),
    ("G", (-0.05, 0.20), (-0.25, 0.50), 0.60),
    ("H", (0.30, 0.25), (0.10, 0.55), 0.60),
    ("I", (-0.30, 0.20), (0.00, 0.45), 0.65),
    ("J", (0.20, 0.20), (0.20, 0.50), 0.55),
    ("K", (-0.10, 0.55), (0.25, 0.40), 0.60),
    ("L", (0.00, 0.40), (-0.30, 0.30), 0.60),
]
MOVEMENTS_A_D = WORKSPACE_MOVEMENTS[:4]

# Table 2: two movements per plane (joint angles deg at rest, duration s, viscosity).
# Movement 1 of each plane uses the Gomi–Osu B of our solution; movement 2 a ten times Table 1
# viscosity on a slow movement, where the Newton-like method fails (docs/baselines.md).
# Horizontal movement 1 is movement A (``movement_a``): its residual-certified solve serves Fig. 4 too.
TABLE2_CASES = [
    dict(
        plane="horizontal",
        movement="1",
        start_deg=None,
        end_deg=None,
        hand=tuple(MOVEMENTS_A_D[0][1:3]),
        duration=MOVEMENTS_A_D[0][3],
        viscosity="gomi-osu",
        movement_a=True,
    ),
    dict(
        plane="horizontal",
        movement="2",
        start_deg=(-20.4, 45.9),
        end_deg=(38.5, 113.6),
        hand=None,
        duration=1.831,
        viscosity=10.0,
    ),
    dict(
        plane="sagittal",
        movement="1",
        start_deg=(10.0, 90.0),
        end_deg=(60.0, 60.0),
        hand=None,
        duration=0.80,
        viscosity="gomi-osu",
    ),
    dict(
        plane="sagittal",
        movement="2",
        start_deg=(70.0, 85.0),
        end_deg=(20.0, 40.0),
        hand=None,
        duration=2.0,
        viscosity=10.0,
    ),
]

# The one-via-point movement of the 2004 paper's Figs. 5-7 (docs/via.md).
VIA_CASE = dict(start=(-0.15, 0.35), end=(0.20, 0.40), via=(0.05, 0.48), duration=0.77, initial_time=0.25)

_N_SAMPLES = 201


def work_units(size: Size) -> dict:
    """Units of work per stage (for a progress bar; :func:`run` reports the same units)."""
    n_fig1 = len(MOVEMENTS_A_D) * len(size.fig1_K) * len(size.fig1_methods)
    return {
        "fig1": n_fig1,
        "fig2": len(MOVEMENTS_A_D),
        "fig3": size.fig3_movements,
        "fig4": 1,
        "table2": len(TABLE2_CASES),
        "robustness": size.robustness_movements * len(size.robustness_factors),
        "via": 2 + len(size.via_betas),
        "handwriting": max(1, size.handwriting_sets),
    }


# -- helpers ------------------------------------------------------------------------------------


def _arm():
    return Arm()


def _problem(arm, plane, T, ths, thf, B):
    return Problem.point_to_point(arm, plane, T, ths, thf, B)


# Where the pointwise Euler–Poisson proof is what is reported, ours is certified by the residual
# (docs/solver.md): movement A of Fig. 4 (its |E₁|, |E₂| are drawn) and Table 2 (the costs of the
# methods side by side with their |E|, ours (wada2001) having no other certificate). Everything
# else (the workspace movements of Figs. 1-3, ours (galerkin) in the robustness grid) needs costs,
# trajectories and B, and is solved together with the default cost certificate by solve_many.
_RESIDUAL = SolverOptions(certificate="residual")


def _criterion(viscosity):
    """``tc`` for a zero constant viscosity (the torque-change criterion), else ``ctc``."""
    return "tc" if viscosity is not None and not isinstance(viscosity, str) and not np.any(viscosity) else "ctc"


def _solve_ctc(arm, plane, ths, thf, T, viscosity, method="galerkin"):
    """One movement certified by the Euler–Poisson residual (see ``_RESIDUAL``)."""
    crit = _criterion(viscosity)
    return solve(
        crit,
        start_angles=ths,
        end_angles=thf,
        duration=T,
        plane=plane,
        arm=arm,
        viscosity=None if crit == "tc" else viscosity,
        method=method,
        throw=False,
        samples=_N_SAMPLES,
        options=_RESIDUAL,
    )


def _solve_together(arm, plane, ths, thf, T, viscosity):
    """Galerkin solves of many movements of one plane and viscosity, in one process (solve_many).

    ``ths``, ``thf`` (n, 2) rad, ``T`` (n,) s. The default cost certificate runs them through the
    stacked kernel together: one compiled call per Newton iteration for the whole batch. Each
    result's ``solve_time_s`` is the batch's wall time over n.
    """
    crit = _criterion(viscosity)
    return list(
        solve_many(
            crit,
            start_angles=np.asarray(ths, float),
            end_angles=np.asarray(thf, float),
            durations=np.asarray(T, float),
            plane=plane,
            arm=arm,
            viscosity=None if crit == "tc" else viscosity,
            samples=_N_SAMPLES,
            backend="serial",
        )
    )


def _ik(arm, p, plane="horizontal"):
    return inverse_kinematics(arm, np.asarray(p, float), plane)


def _rel(a, ref):
    if a is None or ref is None or not np.isfinite(a) or not np.isfinite(ref) or ref == 0:
        return None
    return float((a - ref) / ref)


# -- 2001 paper: Figs. 1-4 ----------------------------------------------------------------------


def workspace_solutions(size: Size) -> dict:
    """Our Gomi–Osu CTC solutions of the workspace movements, solved together (cost certificate).

    The first ``max(4, size.fig3_movements)`` of :data:`WORKSPACE_MOVEMENTS`: A–D (Figs. 1 and 2
    hold their B fixed) and those Fig. 3 draws, each solved once.

    Returns
    -------
    dict
        Movement name -> ``(SolveResult, theta_start (2,) rad, theta_end (2,) rad, T s)``, in the
        order of :data:`WORKSPACE_MOVEMENTS`.
    """
    arm = _arm()
    moves = WORKSPACE_MOVEMENTS[: max(len(MOVEMENTS_A_D), size.fig3_movements)]
    ths = np.array([_ik(arm, s) for _, s, _, _ in moves])
    thf = np.array([_ik(arm, e) for _, _, e, _ in moves])
    T = np.array([m[3] for m in moves])
    res = _solve_together(arm, "horizontal", ths, thf, T, "gomi-osu")
    return {m[0]: (r, ths[k], thf[k], T[k]) for k, (m, r) in enumerate(zip(moves, res, strict=True))}


def movement_a_residual() -> tuple:
    """Movement A certified by the Euler–Poisson residual: Fig. 4 draws its |Eᵢ|, and it is Table 2's
    horizontal movement 1 (the same hands, duration and Gomi–Osu rule), solved once for both.

    Returns
    -------
    (SolveResult, theta_start (2,) rad, theta_end (2,) rad, T s)
    """
    arm = _arm()
    name, s, e, T = MOVEMENTS_A_D[0]
    ths, thf = _ik(arm, s), _ik(arm, e)
    return _solve_ctc(arm, "horizontal", ths, thf, T, "gomi-osu"), ths, thf, T


def _a_to_d(solutions):
    return {name: solutions[name] for name, *_ in MOVEMENTS_A_D}


def fig1(size: Size, solutions, tick) -> dict:
    """|E|max (Eq. 21, 201 points) and its relative version against K, per movement and method.

    ``solutions``: :func:`workspace_solutions` (the B of A–D is held fixed). ``best_K`` of a curve:
    the first K at the residual's floor (its |E|max within 10 times the smallest).
    """
    arm = _arm()
    curves = []
    refs = _a_to_d(solutions)
    for name, (r, ths, thf, T) in refs.items():
        prob = _problem(arm, "horizontal", T, ths, thf, r.viscosity)
        for method in size.fig1_methods:
            rows = []
            for K in size.fig1_K:
                t0 = time.perf_counter()
                sol = solve_fixed_B(prob, K, method)  # from the angle-jerk start, as the paper
                emax, erel, _ = ep_residual(sol.layout, sol.u)
                rows.append(
                    dict(
                        K=int(K),
                        ep_max=emax,
                        ep_rel=erel,
                        iterations=int(sol.iterations),
                        converged=bool(sol.converged),
                        time_s=time.perf_counter() - t0,
                    )
                )
                tick("fig1")
            # the first K at the residual's floor (within 10x of the smallest |E|max): past it the
            # residual is rounding, and which K has the smallest is noise
            floor = min((q["ep_max"] for q in rows if np.isfinite(q["ep_max"])), default=np.inf)
            best = next((q for q in rows if np.isfinite(q["ep_max"]) and q["ep_max"] <= 10 * floor), rows[0])
            curves.append(dict(movement=name, method=method, rows=rows, best_K=best["K"], best_ep_max=best["ep_max"]))
    return dict(
        curves=curves,
        viscosity={k: v[0].viscosity.tolist() for k, v in refs.items()},
        units={"ep_max": "N^2*m^2/(s^2*rad)", "ep_rel": "1"},
    )


def fig2(size: Size, solutions, tick) -> dict:
    """|E|max at the collocation points per iteration of the paper's method (wada2001) at fixed K.

    ``solutions``: :func:`workspace_solutions` (the B of A–D is held fixed). ``best_K`` of a curve:
    the first K at the residual's floor (its |E|max within 10 times the smallest).
    """
    arm = _arm()
    curves = []
    for name, (r, ths, thf, T) in _a_to_d(solutions).items():
        prob = _problem(arm, "horizontal", T, ths, thf, r.viscosity)
        conv = solve_fixed_B(prob, size.fig2_K, "wada2001")  # stops when the coefficients settle
        # run on for the plot: tol = 0 never stops early
        long = solve_fixed_B(prob, size.fig2_K, "wada2001", tol=0.0, max_iter=size.fig2_iterations)
        emax, erel, _ = ep_residual(conv.layout, conv.u)
        curves.append(
            dict(
                movement=name,
                history=[float(h) for h in long.history],
                iterations_to_converge=int(conv.iterations),
                converged=bool(conv.converged),
                ep_max_final=emax,
                ep_rel_final=erel,
            )
        )
        tick("fig2")
    return dict(
        K=size.fig2_K,
        collocation_points=4 * (size.fig2_K + 1) + 1,
        curves=curves,
        units={"history": "N^2*m^2/(s^2*rad)"},
    )


def fig3(size: Size, solutions, tick) -> dict:
    """Horizontal CTC movements across the workspace: paths, speeds, and whether Newton-like solves them.

    ``solutions``: :func:`workspace_solutions`; the Newton-like method gets the B of ours.
    """
    arm = _arm()
    moves = []
    for name, s, e, _ in WORKSPACE_MOVEMENTS[: size.fig3_movements]:
        r, ths, thf, T = solutions[name]
        n = newton_like(arm, "horizontal", ths, thf, T, r.viscosity, max_nodes=size.newton_max_nodes)
        moves.append(
            dict(
                name=name,
                start=list(s),
                end=list(e),
                duration=T,
                converged=bool(r.converged),
                status=r.status,
                cost=r.cost,
                basis_size=r.basis_size,
                cost_change=r.cost_change,
                viscosity=r.viscosity.tolist(),
                newton_converged=bool(n.converged),
                newton_status=n.status,
                t=r.t.tolist(),
                hand=r.hand.tolist(),
                speed=r.speed.tolist(),
                theta_start=ths.tolist(),
                theta_end=thf.tolist(),
                peak_speed=float(np.max(r.speed)),
            )
        )
        tick("fig3")
    return dict(
        movements=moves,
        arm={"L1": arm.L1, "L2": arm.L2},
        units={"hand": "m", "speed": "m/s", "t": "s", "cost": "N^2*m^2/s", "theta": "rad"},
    )


def fig4(size: Size, a_residual, tick) -> dict:
    """|E₁|, |E₂| along movement A (201 points of normalized time): ours and the Newton-like method.

    ``a_residual``: :func:`movement_a_residual`, ours certified pointwise.
    """
    arm = _arm()
    r, ths, thf, T = a_residual
    s = np.linspace(0.0, 1.0, _N_SAMPLES)
    E_ours = euler_poisson_along(r.trajectory, s * T, r.viscosity)[0]
    n = newton_like(arm, "horizontal", ths, thf, T, r.viscosity, max_nodes=size.newton_max_nodes)
    try:
        E_newton = n.ep_values(s * T)
    except Exception:  # no usable trajectory: nothing to draw
        E_newton = np.full((s.size, 2), np.nan)
    tick("fig4")
    return dict(
        movement="A",
        s=s.tolist(),
        ours=np.abs(E_ours).tolist(),
        newton=np.abs(E_newton).tolist(),
        newton_converged=bool(n.converged),
        newton_status=n.status,
        ours_max=float(np.max(np.sum(np.abs(E_ours), axis=1))),
        newton_max=float(np.nanmax(np.sum(np.abs(E_newton), axis=1))),
        units={"ours": "N^2*m^2/(s^2*rad)", "newton": "N^2*m^2/(s^2*rad)", "s": "t/T"},
    )


# -- 2001 paper: Table 2 and robustness ---------------------------------------------------------


def _baseline_row(res, ref_cost):
    return dict(
        cost=float(res.cost) if np.isfinite(res.cost) else None,
        converged=bool(res.converged),
        status=res.status,
        iterations=int(res.iterations),
        time_s=float(res.solve_time_s),
        rel_diff=_rel(res.cost, ref_cost) if res.converged else None,
    )


def _verdict(row_cost, converged, ref_cost):
    """'yes', 'equal' (below ours within OURS_LE_TOL), 'NO' or 'n/a' (did not converge)."""
    if not converged or row_cost is None:
        return "n/a"
    d = (row_cost - ref_cost) / ref_cost
    if d >= 0:
        return "yes"
    return "equal" if d >= -OURS_LE_TOL else "NO"


def _table2_case(job) -> tuple:
    """One case of Table 2, every method: a task of :func:`table2`.

    ``job``: ``(case, size, ours)`` with ``case`` an entry of :data:`TABLE2_CASES` and ``ours``
    the residual-certified solve of the case if there is one already (movement A), else None.
    Returns ``(rows, case summary)``.
    """
    c, size, g = job
    arm = _arm()
    plane, T = c["plane"], c["duration"]
    if c["hand"] is not None:
        ths, thf = _ik(arm, c["hand"][0], plane), _ik(arm, c["hand"][1], plane)
    else:
        ths, thf = np.radians(c["start_deg"]), np.radians(c["end_deg"])
    visc = c["viscosity"] if isinstance(c["viscosity"], str) else float(c["viscosity"]) * arm.B
    rows = []
    # a worker process starts without the caller's floating-point settings (see _run)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if g is not None:
            tg = g.solve_time_s
        else:
            t0 = time.perf_counter()
            g = _solve_ctc(arm, plane, ths, thf, T, visc, "galerkin")
            tg = time.perf_counter() - t0
        B = g.viscosity
        t0 = time.perf_counter()
        w = _solve_ctc(arm, plane, ths, thf, T, B, "wada2001")  # at our B (fixed), as the baselines
        tw = time.perf_counter() - t0
        ref = g.cost
        results = {
            "ours-galerkin": dict(
                cost=g.cost,
                converged=bool(g.converged),
                status=g.status,
                iterations=int(g.iterations),
                time_s=tg,
                rel_diff=0.0,
                basis_size=g.basis_size,
                ep_residual_rel=g.ep_residual_rel,
            ),
            "ours-wada2001": dict(
                cost=w.cost,
                converged=bool(w.converged),
                status=w.status,
                iterations=int(w.iterations),
                time_s=tw,
                rel_diff=_rel(w.cost, ref),
                basis_size=w.basis_size,
                ep_residual_rel=w.ep_residual_rel,
            ),
        }
        n = newton_like(arm, plane, ths, thf, T, B, max_nodes=size.newton_max_nodes)
        results["newton-like"] = _baseline_row(n, ref)
        results["newton-like"]["ep_residual_rel"] = n.ep_residual_rel
        results["steepest-descent"] = _baseline_row(steepest_descent(arm, plane, ths, thf, T, B), ref)
        if size.table2_firm:
            results["firm"] = _baseline_row(firm(arm, plane, ths, thf, T, B, n_grid=size.firm_n_grid), ref)
    for method, r in results.items():
        ours_ok = g.converged and w.converged
        row = dict(
            plane=plane,
            movement=c["movement"],
            method=method,
            label=METHOD_LABELS[method],
            cost=r["cost"] if r["converged"] else None,
            raw_cost=r["cost"],
            converged=r["converged"],
            status=r["status"],
            iterations=r["iterations"],
            time_s=r["time_s"],
            rel_diff=r["rel_diff"] if r["converged"] else None,
            ours_le=(
                "—"
                if method.startswith("ours")
                else (_verdict(r["cost"], r["converged"], ref) if ours_ok else "ours failed")
            ),
        )
        for k in ("basis_size", "ep_residual_rel"):
            if k in r:
                row[k] = r[k]
        rows.append(row)
    case = dict(
        plane=plane,
        movement=c["movement"],
        theta_start_deg=np.degrees(ths).round(3).tolist(),
        theta_end_deg=np.degrees(thf).round(3).tolist(),
        duration=T,
        viscosity_rule=c["viscosity"] if isinstance(c["viscosity"], str) else f"{c['viscosity']:g} x Table 1",
        viscosity=B.tolist(),
        ours_cost=ref,
        newton_fails_ours_converges=bool(g.converged and not n.converged),
    )
    return rows, case


def table2(size: Size, tick, a_residual=None) -> dict:
    """Cost by method for two movements per plane; baselines at the B of our solution.

    The cases are independent, one task each over ``size.workers`` processes (FIRM alone takes
    seconds per converging case). ``a_residual``: :func:`movement_a_residual`, used as ours
    (galerkin) of the case that is movement A instead of solving it again (None: solved there).
    """
    jobs = [(c, size, a_residual[0] if c.get("movement_a") and a_residual is not None else None) for c in TABLE2_CASES]
    done = [0]

    def progress(n_done, total):
        tick("table2", n_done - done[0])
        done[0] = n_done

    solved = map_chunks(_table2_case, jobs, workers=size.workers, chunk_size=1, progress=progress)
    rows = [r for case_rows, _ in solved for r in case_rows]
    cases = [case for _, case in solved]
    viol = [r for r in rows if r["ours_le"] == "NO"]
    return dict(
        rows=rows,
        cases=cases,
        ours_le_all=not viol,
        violations=viol,
        tolerance=OURS_LE_TOL,
        newton_failures_ours_converged=[
            f"{c['plane']} {c['movement']}" for c in cases if c["newton_fails_ours_converges"]
        ],
        units={"cost": "N^2*m^2/s", "viscosity": "N*m*s/rad", "time_s": "s"},
    )


def _robustness_movements(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for k in range(n):
        plane = "horizontal" if k % 2 == 0 else "sagittal"
        lo, hi = (-30.0, 120.0) if plane == "horizontal" else (-20.0, 130.0)
        while True:
            ths = np.radians([rng.uniform(lo, hi), rng.uniform(20, 160)])
            thf = np.radians([rng.uniform(lo, hi), rng.uniform(20, 160)])
            if np.max(np.abs(thf - ths)) >= np.radians(15):
                break
        yield plane, ths, thf, float(rng.uniform(0.4, 2.0))


def _galerkin_grid(arm, moves, factors) -> dict:
    """Ours (galerkin) on every movement × factor, solved together per plane and factor (cost certificate).

    Returns ``{(movement index, factor): row dict}`` with ``converged``, ``status``, ``cost`` and
    ``time_s`` (the batch's wall time over its movements).
    """
    out = {}
    for plane in ("horizontal", "sagittal"):
        idx = [k for k, m in enumerate(moves) if m[0] == plane]
        if not idx:
            continue
        ths, thf = np.array([moves[k][1] for k in idx]), np.array([moves[k][2] for k in idx])
        T = np.array([moves[k][3] for k in idx])
        for f in factors:
            for k, r in zip(idx, _solve_together(arm, plane, ths, thf, T, float(f) * arm.B), strict=True):
                out[k, float(f)] = dict(
                    converged=bool(r.converged), status=r.status, cost=r.cost, time_s=float(r.solve_time_s)
                )
    return out


def _robustness_row(job) -> dict:
    """Every method but ours (galerkin) on one movement and viscosity factor: a task of :func:`robustness`.

    ``job``: ``(plane, theta_start (2,) rad, theta_end (2,) rad, T s, factor, methods, newton_max_nodes)``.
    Returns method -> ``{converged, status, cost, time_s}``.
    """
    plane, ths, thf, T, f, methods, max_nodes = job
    arm = _arm()
    B = float(f) * arm.B
    out = {}
    # a worker process starts without the caller's floating-point settings: diverging baselines
    # overflow on their way out and report it, as in _run
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for m in methods:
            t0 = time.perf_counter()
            if m == "ours-wada2001":
                r = _solve_ctc(arm, plane, ths, thf, T, B, "wada2001")
                cost = r.cost
            else:
                fn = {"newton-like": newton_like, "steepest-descent": steepest_descent, "firm": firm}[m]
                r = fn(arm, plane, ths, thf, T, B, **(dict(max_nodes=max_nodes) if m == "newton-like" else {}))
                cost = float(r.cost) if np.isfinite(r.cost) else None
            out[m] = dict(converged=bool(r.converged), status=r.status, cost=cost, time_s=time.perf_counter() - t0)
    return out


def robustness(size: Size, tick) -> dict:
    """Share of converged solves per method over movements × viscosity factors (× Table 1).

    Ours (galerkin) is certified by the cost (the default) and its movements are solved together
    in this process (:func:`_galerkin_grid`). The other methods solve one movement at a time
    (ours (wada2001), the paper's collocation iteration, with its only certificate, the residual;
    the baselines by their own stopping rules), one task per movement and factor over
    ``size.workers`` processes (:func:`armtraj._parallel.map_chunks`).
    """
    arm = _arm()
    moves = list(_robustness_movements(size.robustness_movements, size.seed))
    galerkin = _galerkin_grid(arm, moves, size.robustness_factors) if "ours-galerkin" in size.robustness_methods else {}
    others = tuple(m for m in size.robustness_methods if m != "ours-galerkin")
    grid = [(k, float(f)) for k in range(len(moves)) for f in size.robustness_factors]
    jobs = [(*moves[k], f, others, size.newton_max_nodes) for k, f in grid]
    done = [0]

    def progress(n_done, total):
        tick("robustness", n_done - done[0])
        done[0] = n_done

    solved = map_chunks(_robustness_row, jobs, workers=size.workers, chunk_size=1, progress=progress)
    rows = []
    for (k, f), theirs in zip(grid, solved, strict=True):
        plane, ths, thf, T = moves[k]
        row = dict(
            plane=plane,
            start_deg=np.degrees(ths).round(2).tolist(),
            end_deg=np.degrees(thf).round(2).tolist(),
            duration=T,
            factor=f,
            methods={},
        )
        for m in size.robustness_methods:
            row["methods"][m] = dict(galerkin[k, f]) if m == "ours-galerkin" else theirs[m]
        ours = row["methods"].get("ours-galerkin")
        ref = ours["cost"] if ours is not None and ours["converged"] else None
        for d in row["methods"].values():
            d["rel_diff"] = _rel(d["cost"], ref) if d["converged"] and ref is not None else None
            d["below_ours"] = bool(d["rel_diff"] is not None and d["rel_diff"] < -OURS_LE_TOL)
        rows.append(row)
    summary = []
    for m in size.robustness_methods:
        per = {}
        for f in size.robustness_factors:
            sel = [r["methods"][m] for r in rows if r["factor"] == float(f)]
            per[f"{f:g}"] = dict(n=len(sel), converged=sum(d["converged"] for d in sel))
        allm = [r["methods"][m] for r in rows]
        summary.append(
            dict(
                method=m,
                label=METHOD_LABELS[m],
                by_factor=per,
                n=len(allm),
                converged=sum(d["converged"] for d in allm),
                share=(sum(d["converged"] for d in allm) / len(allm)) if allm else None,
                below_ours=sum(d["below_ours"] for d in allm),
                max_rel_above_ours=max((d["rel_diff"] for d in allm if d["rel_diff"] is not None), default=None),
                median_time_s=float(np.median([d["time_s"] for d in allm])) if allm else None,
                failures={
                    st: sum(1 for d in allm if not d["converged"] and d["status"] == st)
                    for st in sorted({d["status"] for d in allm if not d["converged"]})
                },
            )
        )
    newton_fail_ours_ok = sum(
        1
        for r in rows
        if "newton-like" in r["methods"]
        and "ours-galerkin" in r["methods"]
        and not r["methods"]["newton-like"]["converged"]
        and r["methods"]["ours-galerkin"]["converged"]
    )
    return dict(
        rows=rows,
        summary=summary,
        factors=[float(f) for f in size.robustness_factors],
        methods=list(size.robustness_methods),
        newton_fails_ours_converges=newton_fail_ours_ok,
        newton_max_nodes=size.newton_max_nodes,
        settings=dict(
            durations_s=[0.4, 2.0],
            elbow_deg=[20, 160],
            seed=size.seed,
            shoulder_deg={"horizontal": [-30, 120], "sagittal": [-20, 130]},
        ),
    )


# -- 2004 paper: Figs. 5-7 and handwriting ------------------------------------------------------


def _via_dict(r, label):
    t = np.linspace(0.0, r.duration, _N_SAMPLES)
    return dict(
        label=label,
        times_method=r.times_method,
        converged=bool(r.converged),
        status=r.status,
        time_converged=bool(r.time_converged),
        via_times=np.asarray(r.via_times).tolist(),
        cost=float(r.cost),
        iterations=int(r.time_iterations),
        cost_history=[float(c) for c in r.cost_history],
        dt_std_history=[float(c) for c in r.dt_std_history],
        duration_gradient=None if r.duration_gradient is None else np.asarray(r.duration_gradient).tolist(),
        t=t.tolist(),
        hand=np.asarray(r.trajectory.hand(t)).tolist(),
        speed=np.asarray(r.trajectory.speed(t)).tolist(),
    )


def via_experiment(size: Size, tick) -> dict:
    """The one-via-point CTC movement at the initial via time and after the via-time iterations."""
    c = VIA_CASE
    args = ("ctc", c["start"], c["end"], c["duration"], [c["via"]])
    runs = []
    r0 = solve_via(*args, via_times=[c["initial_time"]], times="given", throw=False)
    runs.append(dict(_via_dict(r0, f"initial via time {c['initial_time']:g} s"), key="initial"))
    tick("via")
    for beta in size.via_betas:
        r = solve_via(
            *args, via_times=[c["initial_time"]], times="wada2004", throw=False, time_options=TimeOptions(beta=beta)
        )
        runs.append(dict(_via_dict(r, f"wada2004, β = {beta:g} s"), key=f"wada2004-beta{beta:g}", beta=beta))
        tick("via")
    r = solve_via(*args, via_times=[c["initial_time"]], times="optimal", throw=False)
    runs.append(dict(_via_dict(r, "optimal"), key="optimal"))
    tick("via")
    opt_cost = runs[-1]["cost"]
    for d in runs:
        d["rel_above_optimal"] = _rel(d["cost"], opt_cost)
    return dict(
        case={k: (list(v) if isinstance(v, tuple) else v) for k, v in c.items()},
        runs=runs,
        units={
            "cost": "N^2*m^2/s",
            "dt_std_history": "N^2*m^2/s^2",
            "via_times": "s",
            "hand": "m",
            "speed": "m/s",
            "duration_gradient": "N^2*m^2/s^2",
        },
    )


def handwriting(size: Size, tick):
    """(summary dict, HandwritingResult or None): the handwriting experiment on one LASA shape."""
    if size.handwriting_sets <= 0:
        tick("handwriting")
        return dict(skipped=True, reason="disabled by the run size (handwriting_sets = 0)"), None
    if not datasets.lasa_available():
        tick("handwriting")
        return dict(skipped=True, reason="the LASA data is not installed (pip install 'armtraj[datasets]')"), None
    rec = datasets.load_lasa(size.handwriting_shape)
    xy, scale, offset = place_in_workspace(rec.xy)
    t, p = prepare_recording(Recording(rec.subject, rec.trial, rec.t, xy))
    res = handwriting_experiment(
        t, p, name=rec.trial, n_sets=size.handwriting_sets, seed=size.seed, workers=size.workers
    )
    tick("handwriting", max(1, size.handwriting_sets))
    d = res.to_dict()
    d.update(skipped=False, placement={"scale": scale, "offset": offset.tolist()}, shape=size.handwriting_shape)
    return d, res


# -- the whole run ------------------------------------------------------------------------------


def _stage_progress(progress, size: Size):
    """(tick(stage, n), close()) for :func:`run`'s ``progress``: None/False, True (a tqdm bar) or a callable."""
    if progress is None or progress is False:
        return (lambda stage, n=1: None), (lambda: None)
    if progress is True:
        bar = tqdm(total=sum(work_units(size).values()), desc="reproduce", unit="solve")

        def tick(stage, n=1):
            bar.set_description(f"reproduce: {stage}", refresh=False)
            bar.update(n)

        return tick, bar.close
    if callable(progress):
        return (lambda stage, n=1: progress(stage, n)), (lambda: None)
    raise InputError(f"progress: expected True, False or a callable progress(stage, n), got {progress!r}")


def run(size: Size | str = "quick", progress: bool | Callable[[str, int], None] | None = None) -> dict:
    """Compute every figure's and table's numbers.

    Parameters
    ----------
    size : Size or ``"quick"`` / ``"full"``
    progress : bool or callable, optional
        True: a tqdm progress bar (stderr) over the units of work of
        :func:`work_units`; a callable: ``progress(stage, n)`` after each ``n``
        units of work of the stage (``fig1`` ...); None or False: nothing.

    Returns
    -------
    dict
        Keys ``fig1``, ``fig2``, ``fig3``, ``fig4``, ``table2``, ``robustness``, ``via``,
        ``handwriting`` (plain data, JSON-ready), ``size``, ``timings`` (s per stage) and
        ``_handwriting_result`` (the :class:`armtraj.analysis.handwriting.HandwritingResult` for the
        figures, or None; not for JSON).
    """
    if isinstance(size, str):
        size = SIZES[size]
    tick, close = _stage_progress(progress, size)
    try:
        return _run(size, tick)
    finally:
        close()


def _run(size: Size, tick) -> dict:
    out: dict = {"size": dataclasses.asdict(size), "timings": {}}
    t_all = time.perf_counter()

    def timed(key, fn, *a):
        t0 = time.perf_counter()
        v = fn(*a)
        out["timings"][key] = time.perf_counter() - t0
        return v

    # One BLAS thread, as inside armtraj.solve: the small dense factorizations of solve_fixed_B and
    # the baselines are slower, and their times erratic, with threads competing on a busy machine.
    # Diverging baselines (the point of Table 2) overflow on their way out; they report it, so the
    # floating-point warnings are silenced.
    with single_thread_blas(), np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        solutions = timed("workspace_solves", workspace_solutions, size)
        a_residual = timed("movement_a_residual", movement_a_residual)
        out["fig1"] = timed("fig1", fig1, size, solutions, tick)
        out["fig2"] = timed("fig2", fig2, size, solutions, tick)
        out["fig3"] = timed("fig3", fig3, size, solutions, tick)
        out["fig4"] = timed("fig4", fig4, size, a_residual, tick)
        out["table2"] = timed("table2", table2, size, tick, a_residual)
        out["robustness"] = timed("robustness", robustness, size, tick)
        out["via"] = timed("via", via_experiment, size, tick)
    hw, hw_res = timed("handwriting", handwriting, size, tick)
    out["handwriting"] = hw
    out["_handwriting_result"] = hw_res
    out["timings"]["total_compute"] = time.perf_counter() - t_all
    return out


# -- report -------------------------------------------------------------------------------------


def _fmt_cost(v):
    return "–" if v is None else f"{v:.6f}"


def _fmt_rel(v):
    if v is None:
        return ""
    return "0" if v == 0 else f"{v:+.1e}"


def report_markdown(res: dict, figures: dict | None = None) -> str:
    """The Markdown report: tables, figure links with short captions, checks.

    ``figures`` maps figure keys (``fig1`` …) to file names relative to the report.
    """
    figures = figures or {}
    size = res["size"]
    t2 = res["table2"]
    lines = [f"# armtraj reproduce ({size['name']} run)", ""]
    lines += [
        "Figures and tables of Wada et al. (2001) and Wada & Kawato (2004), regenerated with "
        "armtraj's own code. Every number is in `results.json`; units SI (costs N²·m²/s, Euler–Poisson "
        "residuals N²·m²/(s²·rad)).",
        "",
    ]
    # checks first
    lines += ["## Checks", ""]
    if t2["ours_le_all"]:
        lines.append(
            f"* **Table 2: our cost ≤ every converged baseline's in every case** (a baseline below ours "
            f"by at most {OURS_LE_TOL:g} relative is counted as equal and marked 'equal')."
        )
    else:
        lines.append(
            "* **CHECK FAILED: a converged baseline has a lower cost than ours** in: "
            + "; ".join(
                f"{v['plane']} {v['movement']}, {v['label']} ({_fmt_rel(v['rel_diff'])})" for v in t2["violations"]
            )
        )
    nf = t2["newton_failures_ours_converged"]
    lines.append(
        "* The Newton-like method fails and ours converges in Table 2 case(s): "
        + (", ".join(nf) if nf else "**none found**")
        + "."
    )
    rb = res["robustness"]
    lines.append(
        f"* Robustness grid: the Newton-like method failed where ours (galerkin) converged in "
        f"{rb['newton_fails_ours_converges']} of {len(rb['rows'])} solves; converged baselines below "
        f"ours: {sum(s['below_ours'] for s in rb['summary'])}."
    )
    lines.append("")

    def fig(key, caption):
        if key in figures:
            lines.extend([f"![{key}]({figures[key]})", "", f"*{caption}*", ""])

    # Fig. 1
    lines += ["## Wada et al. (2001)", "", "### Fig. 1: |E|max against the basis size K", ""]
    f1 = res["fig1"]
    fig(
        "fig1",
        "|E|max of Eq. (21) on 201 points (left) and relative to the size of the Euler–Poisson terms "
        "(right) against K, for the horizontal CTC movements A–D of Fig. 3, each K solved from the "
        "angle-jerk start at the fixed Gomi–Osu B of the converged solution; solid galerkin, dashed "
        "wada2001 (the paper's iteration).",
    )
    lines += [
        "First K at the residual's floor: the smallest K whose \\|E\\|max is within 10 times the smallest "
        "(beyond it the residual is rounding).",
        "",
        "| movement | method | first K at the floor | \\|E\\|max there | \\|E\\|max at largest K |",
        "|---|---|---|---|---|",
    ]
    for c in f1["curves"]:
        lines.append(
            f"| {c['movement']} | {c['method']} | {c['best_K']} | {c['best_ep_max']:.2e} | "
            f"{c['rows'][-1]['ep_max']:.2e} |"
        )
    lines.append("")
    # Fig. 2
    f2 = res["fig2"]
    lines += [f"### Fig. 2: |E|max against iteration (wada2001, K = {f2['K']})", ""]
    fig(
        "fig2",
        f"|E|max at the {f2['collocation_points']} collocation points per iteration of the paper's "
        f"iteration (Eq. 20), movements A–D, run for {size['fig2_iterations']} iterations.",
    )
    lines += ["| movement | iterations to converge | \\|E\\|max (201 points) | relative |", "|---|---|---|---|"]
    for c in f2["curves"]:
        lines.append(
            f"| {c['movement']} | {c['iterations_to_converge']} | {c['ep_max_final']:.2e} | {c['ep_rel_final']:.1e} |"
        )
    lines.append("")
    # Fig. 3
    f3 = res["fig3"]
    lines += ["### Fig. 3: CTC movements across the horizontal workspace", ""]
    fig(
        "fig3",
        "Hand paths (left; the shoulder at the origin, the arm drawn at each start posture) and "
        "tangential speed profiles (right) of minimum commanded torque change movements with the "
        "Gomi–Osu viscosity. Thick lines: movements the Newton-like method fails on.",
    )
    lines += [
        "| movement | start → end (m) | T (s) | cost | peak speed (m/s) | ours | Newton-like |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in f3["movements"]:
        lines.append(
            f"| {m['name']} | ({m['start'][0]:.2f}, {m['start'][1]:.2f}) → ({m['end'][0]:.2f}, "
            f"{m['end'][1]:.2f}) | {m['duration']:g} | {m['cost']:.4f} | {m['peak_speed']:.3f} | "
            f"{'converged' if m['converged'] else m['status']} | "
            f"{'converged' if m['newton_converged'] else m['newton_status']} |"
        )
    lines.append("")
    # Fig. 4
    f4 = res["fig4"]
    lines += ["### Fig. 4: |E₁|, |E₂| along movement A", ""]
    fig(
        "fig4",
        "Absolute Euler–Poisson residuals of the shoulder (E₁) and elbow (E₂) against normalized "
        "time, ours (galerkin) against the Newton-like method (solve_bvp collocation), movement A.",
    )
    lines += [f"max Σ|Eᵢ|: ours {f4['ours_max']:.2e}, Newton-like {f4['newton_max']:.2e} ({f4['newton_status']}).", ""]
    # Table 2
    lines += ["### Table 2: cost by method", ""]
    lines += [
        "Cost ½∫Σ(dτᵢ/dt)² dt (N²·m²/s). Movement 1 of each plane: CTC with the Gomi–Osu B of our "
        "solution, held fixed for every other method (they take a constant B). Movement 2: a slow "
        "movement with ten times the Table 1 viscosity, where the Newton-like method fails. '–': the "
        "method did not converge (its status in brackets). Ours is certified here by the Euler–Poisson "
        "residual (relative |E|max ≤ 1e-6), the measure by which the paper compares the methods. "
        "'ours ≤' compares with ours (galerkin): yes, "
        f"equal (below by ≤ {OURS_LE_TOL:g} relative), or NO.",
        "",
    ]
    for c in t2["cases"]:
        lines.append(
            f"* {c['plane']} {c['movement']}: θ {tuple(c['theta_start_deg'])} → "
            f"{tuple(c['theta_end_deg'])} deg, T = {c['duration']:g} s, B = {c['viscosity_rule']} "
            f"({np.round(c['viscosity'], 4).tolist()} N·m·s/rad)"
        )
    lines += ["", "| plane | movement | method | cost | relative to ours | ours ≤ |", "|---|---|---|---|---|---|"]
    for r in t2["rows"]:
        cost = _fmt_cost(r["cost"]) if r["converged"] else f"– ({r['status']})"
        ok = r["ours_le"]
        ok = f"**{ok}**" if ok == "NO" else ok
        lines.append(f"| {r['plane']} | {r['movement']} | {r['label']} | {cost} | {_fmt_rel(r['rel_diff'])} | {ok} |")
    lines.append("")
    # robustness
    lines += ["### Robustness: share of converged solves", ""]
    lines += [
        f"{len(rb['rows'])} solves per method: {size['robustness_movements']} random movements (both "
        f"planes alternately, elbow 20–160°, T 0.4–2 s, seed {size['seed']}) × viscosity "
        + ", ".join(f"{f:g}" for f in rb["factors"])
        + " × Table 1 (0 is TC). Newton-like with "
        f"max_nodes {rb['newton_max_nodes']}. Ours counts as converged only with its certificate: "
        "ours (galerkin) the cost certificate (the cost changes by ≤ 1e-9 relative on enlarging the "
        "basis; its movements solved together, the time per solve is the batch's over its movements), "
        "ours (wada2001) the Euler–Poisson residual (relative |E|max ≤ 1e-6).",
        "",
    ]
    head = (
        "| method | "
        + " | ".join(f"{f:g} × Table 1" for f in rb["factors"])
        + " | all | largest cost above ours | median time (s) | failures (status) |"
    )
    lines += [head, "|---" * (len(rb["factors"]) + 5) + "|"]
    for s in rb["summary"]:
        cells = [f"{s['by_factor'][f'{f:g}']['converged']}/{s['by_factor'][f'{f:g}']['n']}" for f in rb["factors"]]
        lines.append(
            f"| {s['label']} | "
            + " | ".join(cells)
            + f" | {s['converged']}/{s['n']} ({100 * s['share']:.0f} %) | {_fmt_rel(s['max_rel_above_ours'])} | "
            f"{s['median_time_s']:.3f} | "
            + (", ".join(f"{k} × {v}" for k, v in s["failures"].items()) or "none")
            + " |"
        )
    lines += [
        "",
        "FIRM is not in the robustness grid (3–17 s per solve); its convergence is in Table 2. "
        "`not-converged` of ours (wada2001) is the paper's iteration not settling within its iteration "
        "limit (it converges linearly, slowest without viscosity: docs/solver.md); `max-nodes` of the "
        "Newton-like method is solve_bvp's mesh limit, reached on slow, strongly viscous movements "
        "(docs/baselines.md). Ours (galerkin) is the default method of `armtraj.solve`.",
        "",
    ]
    # 2004
    v = res["via"]
    c = v["case"]
    lines += ["## Wada & Kawato (2004)", "", "### Figs. 5–7: one via point", ""]
    lines += [
        f"Start ({c['start'][0]}, {c['start'][1]}) m, via ({c['via'][0]}, {c['via'][1]}) m, end "
        f"({c['end'][0]}, {c['end'][1]}) m, T = {c['duration']} s, horizontal plane, CTC with the "
        f"Gomi–Osu B, initial via time {c['initial_time']} s.",
        "",
    ]
    fig(
        "fig5_6",
        "Hand paths (Fig. 5) and speed profiles (Fig. 6) at the initial via time (dotted) and after "
        "the via-time iterations.",
    )
    fig(
        "fig7",
        "Total cost and standard deviation of Δt'ᵢ per iteration (Fig. 7) for the paper's iteration "
        "and for the optimal via time.",
    )
    lines += [
        "| run | iterations | via time (s) | cost | above optimal | converged | ∂C*/∂hᵢ (N²·m²/s²) |",
        "|---|---|---|---|---|---|---|",
    ]
    for d in v["runs"]:
        dg = "" if d["duration_gradient"] is None else ", ".join(f"{x:.4g}" for x in d["duration_gradient"])
        lines.append(
            f"| {d['label']} | {d['iterations']} | {', '.join(f'{x:.5f}' for x in d['via_times'])} | "
            f"{d['cost']:.4f} | {_fmt_rel(d['rel_above_optimal'])} | "
            f"{'yes' if d['converged'] else '**no** (' + d['status'] + ')'} | {dg} |"
        )
    lines += [
        "",
        "With the paper's β = 0.65 s the iteration does not converge here: the relaxation's fixed "
        "point is unstable and the via time alternates between two values (a period-2 cycle; "
        "docs/via.md). With a smaller β it converges, to a point where Δt'ᵢ ∝ hᵢ, which is not the "
        "minimum: `optimal` (equal ∂C*/∂hᵢ) has the lowest cost.",
        "",
    ]
    hw = res["handwriting"]
    lines += ["### Handwriting (Figs. 8–12)", ""]
    if hw.get("skipped"):
        lines += [f"Skipped: {hw['reason']}.", ""]
    else:
        lines += [
            f"LASA shape {hw['name']}, placed in front of the body (scale {hw['placement']['scale']:.4g}), "
            f"CTC with the Table 1 viscosity; {hw['via_count']} via points extracted (tolerance "
            f"{hw['extraction']['tolerance'] * 1e3:g} mm, {hw['extraction']['metric']}); "
            f"{hw['settings']['n_sets']} random via-time sets, {hw['settings']['times']} "
            f"(β = {hw['settings']['beta']:g} s, {hw['settings']['iterations']} iterations).",
            "",
            "| error | mean distance (mm) |",
            "|---|---|",
            f"| Err_a (extracted via times) | {hw['err_a'] * 1e3:.3f} |",
            f"| Err_b (optimized from random times) | {hw['err_b'] * 1e3:.3f} |",
            f"| Err_c (random times) | {hw['err_c'] * 1e3:.3f} |",
            "",
        ]
        for key, cap in (
            ("handwriting_extraction", "Via points extracted from the recording and the error."),
            ("handwriting_fig8_random_times", "Random (left) and extracted (right) via times."),
            ("handwriting_fig9_10_optimized", "After the via-time optimization: paths and speeds."),
            ("handwriting_fig11_convergence", "Cost and sd of Δt'ᵢ per iteration, each set."),
            ("handwriting_fig12_half_duration", "Regenerated at half the duration."),
        ):
            fig(key, cap)
    tm = res["timings"]
    lines += ["## Run", "", "| stage | wall time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in tm.items()]
    lines.append("")
    return "\n".join(lines)
