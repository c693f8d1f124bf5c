"""The text the subcommands print: result summaries and tables (strings; the commands print them)."""

from __future__ import annotations

import re

import numpy as np

from armtraj._model.criteria import COST_UNITS

__all__ = [
    "format_summary",
    "format_via_summary",
    "format_extraction",
    "format_handwriting",
    "format_table3",
    "format_table4",
    "format_compare",
    "format_reproduce",
]


# -- armtraj solve / via ------------------------------------------------------------------------


def _fmt_pair(a, fmt: str = ".4g") -> str:
    return "(" + ", ".join(format(float(v), fmt) for v in a) + ")"


def _format_rows(rows) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _elbow_text(result) -> str:
    """The elbow's range along the movement and the joint-limit verdict, for the summary."""
    if result.elbow_range is None:
        return "not evaluated"
    lo, hi = np.degrees(result.elbow_range)
    verdict = (
        "within (0, 180) deg"
        if result.within_joint_limits
        else "OUTSIDE (0, 180) deg: the criteria have no joint limits, this elbow bends backwards "
        "(--strict-limits makes it an error)"
    )
    return f"{lo:.4g} to {hi:.4g} deg, {verdict}"


def _summary_rows(result) -> list[tuple[str, str]]:
    """(label, value) rows of :func:`format_summary`."""
    second = "z" if result.plane == "sagittal" else "y"
    B = np.asarray(result.viscosity)
    rows = [
        ("criterion", result.criterion),
        ("plane", result.plane),
        ("arm", result.arm.name),
        ("duration", f"{result.duration:g} s"),
        (
            "start",
            f"hand (x, {second}) = {_fmt_pair(result.hand[0])} m, "
            f"angles = {_fmt_pair(np.degrees(result.theta[0]))} deg",
        ),
        (
            "end",
            f"hand (x, {second}) = {_fmt_pair(result.hand[-1])} m, "
            f"angles = {_fmt_pair(np.degrees(result.theta[-1]))} deg",
        ),
        ("elbow range", _elbow_text(result)),
        ("cost", f"{result.cost:.10g} {COST_UNITS.get(result.criterion, '')}"),
        ("status", f"{result.status} (converged: {'yes' if result.converged else 'no'})"),
        ("iterations", str(result.iterations)),
        ("solve time", f"{result.solve_time_s:.3g} s"),
        ("peak speed", f"{float(np.max(result.speed)):.4g} m/s"),
    ]
    if result.method is not None:
        rows += [
            ("method", result.method),
            ("K", str(result.basis_size)),
        ]
        if result.cost_change is not None:
            rows.append(("cost change", f"{result.cost_change:.3g} (relative, on enlarging the basis)"))
        else:
            rows += [
                # E_i of Eq. (11) has the units of dF/dtheta_i, F = sum (dtau_i/dt)^2.
                ("|E|max", f"{result.ep_residual_max:.3g} N^2*m^2/(s^2*rad)"),
                ("relative residual", f"{result.ep_residual_rel:.3g}"),
            ]
    b_note = ""
    if result.viscosity_iterations:
        b_note = f" (Gomi-Osu fixed point, {result.viscosity_iterations} updates)"
    rows.append(("B", f"[[{B[0, 0]:.4g}, {B[0, 1]:.4g}], [{B[1, 0]:.4g}, {B[1, 1]:.4g}]] N*m*s/rad{b_note}"))
    return rows


def format_summary(result) -> str:
    """A short human-readable report of a :class:`~armtraj.SolveResult`."""
    return _format_rows(_summary_rows(result))


def format_via_summary(result) -> str:
    """:func:`format_summary` plus the via points, their times, the segment costs and the time optimization."""
    unit = COST_UNITS.get(result.criterion, "")
    second = "z" if result.plane == "sagittal" else "y"
    rows = []
    for k, (t, p) in enumerate(zip(result.via_times, result.via_hand), start=1):
        rows.append((f"via point {k}", f"hand (x, {second}) = {_fmt_pair(p)} m at t = {t:.6g} s"))
    rows += [
        ("via times", ", ".join(f"{t:.6g}" for t in result.via_times) + " s"),
        ("segment costs", ", ".join(f"{c:.6g}" for c in result.segment_costs) + f" {unit}"),
        ("time method", result.times_method),
    ]
    if result.times_method != "given":
        rows += [
            ("initial times", ", ".join(f"{t:.6g}" for t in result.initial_times) + " s"),
            ("time iterations", str(result.time_iterations)),
            ("times converged", "yes" if result.time_converged else "no"),
        ]
        if result.times_method == "wada2004":
            beta = result.request.get("time_options").beta if result.request.get("time_options") else 0.65
            rows.append(("beta", f"{beta:g} s"))
        hist = result.cost_history
        if len(hist) > 1:
            rows.append(("cost history", f"{hist[0]:.6g} -> {hist[-1]:.6g} {unit} ({len(hist)} entries)"))
    if result.duration_gradient is not None:
        rows.append(("dC*/dt_i", ", ".join(f"{g:.6g}" for g in result.duration_gradient) + f" ({unit})/s"))
    return _format_rows(_summary_rows(result) + rows)


# -- armtraj extract / handwriting ----------------------------------------------------------------


def format_extraction(name: str, ex) -> str:
    """The report of an :class:`~armtraj.ExtractionResult`: counts, onset/offset and errors (mm), one line a via point.

    Times are in the recording's clock; the first line holds the answer
    (count, onset, offset, the error the tolerance bounds).
    """
    mm = 1e3
    rule = "5 % rule" if ex.segment == "onset" else "first and last samples"
    filtered = f"filtered recording ({ex.cutoff:g} Hz low-pass; " if ex.cutoff is not None else "recording ("
    second = "z" if getattr(ex, "plane", "horizontal") == "sagittal" else "y"
    lines = [
        f"{name}: {ex.count} via points; onset {ex.onset_s:.4f} s, offset {ex.offset_s:.4f} s ({rule}, the "
        f"recording's clock); max error {ex.max_error * mm:.4g} mm, rms {ex.rms_error * mm:.4g} mm against the "
        f"{filtered}tolerance {ex.tolerance * mm:.4g} mm, {ex.metric}{'' if ex.within_tolerance else ', NOT met'})",
        f"  against the recording as given: max {ex.recorded_max_error * mm:.4g} mm, "
        f"rms {ex.recorded_rms_error * mm:.4g} mm at its {len(ex.recorded_t)} samples from onset to offset",
        f"  boundary {ex.boundary}; {ex.solves} solves in {ex.time_s:.1f} s",
    ]
    for tv, pv in zip(ex.via_times, ex.via, strict=True):
        lines.append(f"  t = {tv:.4f} s   x, {second} = {pv[0]:.4f}, {pv[1]:.4f} m")
    return "\n".join(lines)


def format_handwriting(name: str, res, tolerance: float, metric: str, times: str, duration: float) -> str:
    """The report of a handwriting experiment: Err_a, Err_b, Err_c (mm), the via times, the half-duration shape."""
    mm = 1e3
    t0 = getattr(res, "onset_s", 0.0)  # the result's arrays count from the onset; print the file's clock
    lines = [
        f"{name}: {res.via_count} via points (tolerance {tolerance * mm:g} mm, {metric}); duration {duration:.3f} s, "
        f"onset {t0:.4f} s, offset {getattr(res, 'offset_s', t0 + duration):.4f} s (the recording's clock)",
        f"  Err_a = {res.err_a * mm:.4g} mm  (extracted via times)",
        f"  Err_b = {res.err_b * mm:.4g} mm  (times optimized from {len(res.errors_b)} random sets, {times})",
        f"  Err_c = {res.err_c * mm:.4g} mm  (the random times, not optimized)",
        "  via times (s, the recording's clock), extracted | optimized mean +- sd:",
    ]
    for k in range(res.via_count):
        lines.append(
            f"    {t0 + res.via_times_extracted[k]:7.3f} | {t0 + res.via_times_mean[k]:7.3f} "
            f"+- {res.via_times_sd[k]:.3f}"
        )
    if res.half is not None:
        lines.append(
            f"  half duration {res.half_duration:.3f} s: cost {res.half.cost:.5g} N^2*m^2/s ({res.half.status})"
        )
    return "\n".join(lines)


# -- armtraj compare ------------------------------------------------------------------------------


def _fmt(v, spec: str) -> str:
    width = int(re.match(r"\d*", spec).group() or 0)
    return "-".rjust(width) if v is None else format(v, spec)


def _stars(p) -> str:
    if p is None:
        return ""
    return "**" if p < 0.01 else "*" if p < 0.05 else ""


def format_table3(rows) -> str:
    """Table 3 as text: per subject, criterion rows with r, t, df, p, slope."""
    lines = []
    subj = None
    for r in rows:
        if r["subject"] != subj:
            subj = r["subject"]
            lines.append(
                f"Table 3 - subject {subj} ({r['plane']} plane, n = {r['n']}): predicted vs measured whole deviation"
            )
            lines.append(f"  {'criterion':<9} {'r':>8} {'t':>10} {'df':>5} {'p':>10} {'slope':>8}")
        lines.append(
            f"  {r['criterion']:<9} {_fmt(r['r'], '8.3f')} {_fmt(r['t'], '8.2f') + _stars(r['p']):>10} "
            f"{_fmt(r['df'], '5d')} {_fmt(r['p'], '10.3g')} {_fmt(r['slope'], '8.3f')}"
            + (f"  ({r['note']})" if r["note"] else "")
        )
    return "\n".join(lines)


def format_table4(rows) -> str:
    """Table 4 as text: per subject, pair and measure: t, df, Bonferroni p and the significantly smaller criterion."""
    lines = []
    subj = None
    for r in rows:
        if r["subject"] != subj:
            subj = r["subject"]
            lines.append(
                f"Table 4 - subject {subj} ({r['plane']} plane, n = {r['n']}): paired t-tests of the "
                f"MSEs, Bonferroni x {r['n_comparisons']}"
            )
            lines.append(f"  {'pair':<8} {'measure':<12} {'t':>10} {'df':>5} {'p (corr.)':>10}  smaller")
        lines.append(
            f"  {r['pair']:<8} {r['measure']:<12} {_fmt(r['t'], '8.2f') + _stars(r['p']):>10} "
            f"{_fmt(r['df'], '5d')} {_fmt(r['p'], '10.3g')}  {r['smaller'] or ''}"
            + (f"  ({r['note']})" if r["note"] else "")
        )
    return "\n".join(lines)


def format_compare(analysis, options, t3, t4, elapsed: float) -> str:
    """The report of ``armtraj compare``: counts, default arms, skipped movements (first 20), Tables 3 and 4."""
    lines = [
        f"movements: {analysis.n_movements} in the input, {len(analysis.movements)} analysed, "
        f"{len(analysis.skipped)} skipped; {options.plane} plane; criteria {', '.join(options.criteria)}; "
        f"{elapsed:.1f} s"
    ]
    if analysis.default_arm_subjects:
        lines.append("default arm (no L1, L2 given) for subject(s): " + ", ".join(analysis.default_arm_subjects))
    if analysis.skipped:
        lines.append("skipped:")
        for p in analysis.skipped[:20]:
            lines.append(f"  subject {p.subject} trial {p.trial}: {p.reason}")
        if len(analysis.skipped) > 20:
            lines.append(f"  ... and {len(analysis.skipped) - 20} more (all in summary.json)")
    lines += ["", format_table3(t3), "", format_table4(t4), ""]
    return "\n".join(lines)


# -- armtraj reproduce ----------------------------------------------------------------------------


def format_reproduce(res: dict) -> str:
    """Table 2 (cost per method, '-' where it did not converge) and the robustness counts of a reproduction."""
    t2 = res["table2"]
    lines = ["Table 2 (cost, N^2*m^2/s; '-' did not converge):"]
    for r in t2["rows"]:
        cost = f"{r['cost']:.6f}" if r["converged"] else f"- ({r['status']})"
        lines.append(f"  {r['plane']:10s} {r['movement']}  {r['label']:18s} {cost:>28s}  ours<=: {r['ours_le']}")
    for s in res["robustness"]["summary"]:
        lines.append(f"robustness: {s['label']:18s} {s['converged']}/{s['n']} converged")
    return "\n".join(lines)
