"""Figures of ``armtraj reproduce`` (needs matplotlib), from the plain data of :func:`armtraj.reproduce.compute.run`.

Like :mod:`armtraj.plotting`: matplotlib is imported inside the functions and
every figure is drawn on its own Agg canvas (no display, the caller's pyplot
state untouched; :mod:`armtraj.plotting._figure`). The two-panel figures
(:func:`fig1`, :func:`fig3`, :func:`fig5_6`, :func:`fig7`) draw on a given
``fig=`` (an empty Figure or SubFigure), the one-panel figures (:func:`fig2`,
:func:`fig4`) on a given ``ax=``; each returns the Figure (or SubFigure) it
drew on. Legends sit outside the data, log axes carry at least three labels.
:func:`reproduce_figures` returns the figures by file stem; :func:`render_pngs`
their PNG bytes, for :func:`armtraj.io.results.write_files`.
"""

from __future__ import annotations

import numpy as np

from armtraj._errors import InputError
from armtraj.plotting._figure import log_ticks, new_figure, png_bytes, target_axes, wrap_title
from armtraj.plotting.handwriting import build_extraction_figure, handwriting_figure_makers

__all__ = [
    "reproduce_figures",
    "figure_makers",
    "render_pngs",
    "fig1",
    "fig2",
    "fig3",
    "fig4",
    "fig5_6",
    "fig7",
    "REPORT_KEYS",
]

_E_UNITS = "N²·m²/(s²·rad)"
_COST_UNITS = "N²·m²/s"
_COLOURS = [
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
    "navy",
    "darkgoldenrod",
]


def _figure(w=11.0, h=4.6, ncols=2, ratios=None, fig=None):
    return new_figure(w, h, ncols, ratios, fig=fig)


def _root_figure(ax):
    return ax.figure


def _legend_below(fig, axes, ncols, **kw):
    """One legend for the figure, under its panels, from the labelled lines of ``axes`` (first label wins)."""
    seen = {}
    for a in np.atleast_1d(axes):
        for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    kw.setdefault("fontsize", "small")
    return fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncols=ncols, frameon=False, **kw)


def _positive(y):
    y = np.asarray(y, float)
    return np.where(y > 0, y, np.nan)


def fig1(d, fig=None):
    """Fig. 1: |E|max and relative |E|max against K, per movement and method (two panels, one legend below)."""
    fig, (ax, ax_r) = _figure(h=5.2, fig=fig)
    names = sorted({c["movement"] for c in d["curves"]})
    for c in d["curves"]:
        col = _COLOURS[names.index(c["movement"]) % len(_COLOURS)]
        ls, mk = ("-", "o") if c["method"] == "galerkin" else ("--", "s")
        K = [r["K"] for r in c["rows"]]
        lab = f"{c['movement']}, {c['method']}"
        ax.plot(K, _positive([r["ep_max"] for r in c["rows"]]), ls=ls, marker=mk, ms=3.5, color=col, label=lab)
        ax_r.plot(K, _positive([r["ep_rel"] for r in c["rows"]]), ls=ls, marker=mk, ms=3.5, color=col, label=lab)
    for a, lab, title in (
        (ax, f"|E|max ({_E_UNITS})", "|E|max, Eq. (21), 201 points"),
        (ax_r, "relative |E|max (1)", "relative to the size of the E–P terms"),
    ):
        a.set_yscale("log")
        a.set_xlabel("number of parameters K (basis functions per joint − 1)")
        a.set_ylabel(lab)
        a.set_title(title, fontsize="medium")
        a.grid(True, which="both", alpha=0.3)
        log_ticks(a)
    _legend_below(fig, ax, ncols=4)
    fig.suptitle(
        "Fig. 1: |E|max against K, horizontal CTC movements A–D (fixed Gomi–Osu B); solid: galerkin, dashed: wada2001"
    )
    return fig


def fig2(d, ax=None):
    """Fig. 2: |E|max against the iteration of Eq. (20), A–D (one panel; draws on ``ax`` if given)."""
    ax = target_axes(ax, 7.5, 4.8)
    fig = _root_figure(ax)
    for k, c in enumerate(d["curves"]):
        h = _positive(c["history"])
        ax.plot(
            np.arange(1, len(h) + 1),
            h,
            "-o",
            ms=2.5,
            color=_COLOURS[k],
            label=f"{c['movement']} (converged at {c['iterations_to_converge']})",
        )
    ax.set_yscale("log")
    ax.set_xlabel("iteration d of Eq. (20)")
    ax.set_ylabel(f"|E|max at the collocation points ({_E_UNITS})")
    ax.grid(True, which="both", alpha=0.3)
    log_ticks(ax)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(f"Fig. 2: convergence of the paper's iteration (wada2001, K = {d['K']})", fontsize="medium")
    return fig


def fig3(d, fig=None):
    """Fig. 3: CTC movements across the workspace, paths and speeds (two panels, one legend below)."""
    fig, (ax, ax_v) = _figure(w=12.0, h=5.8, ratios=[1.1, 1.0], fig=fig)
    L1 = d["arm"]["L1"]
    for k, m in enumerate(d["movements"]):
        col = _COLOURS[k % len(_COLOURS)]
        hand = np.asarray(m["hand"])
        lw = 3.2 if not m["newton_converged"] else 1.4
        th = m["theta_start"]
        elbow = [L1 * np.cos(th[0]), L1 * np.sin(th[0])]
        ax.plot([0, elbow[0], hand[0, 0]], [0, elbow[1], hand[0, 1]], "-", color=col, lw=0.8, alpha=0.35)
        ax.plot(hand[:, 0], hand[:, 1], color=col, lw=lw, label=f"{m['name']} ({m['duration']:g} s)")
        ax.plot(*hand[0], "o", color=col, ms=4)
        ax.plot(*hand[-1], "s", color=col, ms=4)
        ax.annotate(m["name"], hand[0], xytext=(-10, 3), textcoords="offset points", fontsize="small", color=col)
        ax_v.plot(m["t"], m["speed"], color=col, lw=lw, label=m["name"])
    ax.plot([0], [0], "ks", ms=8, label="shoulder")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m), to the right")
    ax.set_ylabel("y (m), forward")
    ax.set_title("hand paths (o start, □ end; thin: arm at start)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax_v.set_xlabel("time (s)")
    ax_v.set_ylabel("tangential hand speed (m/s)")
    ax_v.set_title("speed profiles", fontsize="medium")
    ax_v.set_ylim(bottom=0)
    ax_v.grid(True, alpha=0.3)
    _legend_below(fig, ax, ncols=min(7, len(d["movements"]) + 1))
    fails = [m["name"] for m in d["movements"] if not m["newton_converged"]]
    extra = f"; thick: Newton-like fails ({', '.join(fails)})" if fails else "; Newton-like converges on all"
    fig.suptitle(wrap_title("Fig. 3: minimum commanded torque change movements, horizontal plane" + extra, 12.0))
    return fig


def _bands(values: np.ndarray, gap_decades: float = 3.0):
    """Split positive values into a low and a high band at the widest gap of their logs, if it is ``gap_decades`` wide.

    Returns the boolean mask of the low band, or None if there is no such gap.
    """
    v = values[np.isfinite(values) & (values > 0)]
    if v.size < 2:
        return None
    lv = np.sort(np.log10(v))
    k = int(np.argmax(np.diff(lv)))
    if lv[k + 1] - lv[k] < gap_decades:
        return None
    cut = 10.0 ** (0.5 * (lv[k] + lv[k + 1]))
    return values < cut


def fig4_caption(d) -> str:
    """What Fig. 4 shows, with the count of Newton-like samples in its lower band (from the plotted data)."""
    newt = np.asarray(d["newton"], dtype=float)
    total = np.sum(newt, axis=1)
    low = _bands(total)
    text = (
        "Ours (galerkin, a global polynomial) leaves one band of residuals along the whole movement. "
        "The Newton-like method (scipy's solve_bvp) returns a piecewise cubic that satisfies the "
        "collocation equations exactly at its mesh nodes"
    )
    if low is not None and np.any(low):
        lo_max, hi_min = np.nanmax(total[low]), np.nanmin(total[~low & np.isfinite(total)])
        text += (
            f": the {int(np.sum(low))} of {total.size} sample times that fall on a mesh node form the "
            f"lower band (Σ|Eᵢ| ≤ {lo_max:.0e}, round-off); the others lie between nodes, where E is the "
            f"interpolant's error (≥ {hi_min:.0e}), the upper band."
        )
    else:
        text += "; between them E is the interpolant's error."
    return text


def fig4(d, ax=None):
    """Fig. 4: |E₁|, |E₂| along movement A, ours and the Newton-like method (one panel; ``ax`` if given).

    A caption under the panel explains the Newton-like method's two bands (:func:`fig4_caption`).
    """
    ax = target_axes(ax, 8.0, 5.4)
    fig = _root_figure(ax)
    s = np.asarray(d["s"])
    ours, newt = np.asarray(d["ours"]), np.asarray(d["newton"])
    ax.plot(s, _positive(newt[:, 0]), "o", ms=3, mfc="none", color="tab:red", label="|E₁| Newton-like")
    ax.plot(s, _positive(newt[:, 1]), "o", ms=3, mfc="none", color="tab:orange", label="|E₂| Newton-like")
    ax.plot(s, _positive(ours[:, 0]), "*", ms=4, color="tab:blue", label="|E₁| ours")
    ax.plot(s, _positive(ours[:, 1]), "*", ms=4, color="tab:green", label="|E₂| ours")
    ax.set_yscale("log")
    ax.set_xlabel("normalized time t/T (1)")
    ax.set_ylabel(f"|Eᵢ| ({_E_UNITS})")
    ax.grid(True, which="both", alpha=0.3)
    log_ticks(ax)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(f"Fig. 4: Euler–Poisson residuals along movement {d['movement']}", fontsize="medium")
    width = fig.get_size_inches()[0] if hasattr(fig, "get_size_inches") else 8.0
    ax.text(
        0.0,
        -0.13,
        wrap_title(fig4_caption(d), width, 9.0),
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=9,
        color="0.25",
    )
    return fig


def fig5_6(d, fig=None):
    """Figs. 5–6: the one-via-point movement, path and speed per via-time run (two panels, one legend below)."""
    fig, (ax, ax_v) = _figure(w=12.0, h=5.8, ratios=[1.1, 1.0], fig=fig)
    c = d["case"]
    for k, r in enumerate(d["runs"]):
        hand = np.asarray(r["hand"])
        ls = ":" if r["key"] == "initial" else "-"
        col = "0.35" if r["key"] == "initial" else _COLOURS[k % len(_COLOURS)]
        vt = ", ".join(f"{x:.3f}" for x in r["via_times"])
        lab = f"{r['label']}: via time {vt} s" + ("" if r["converged"] else " (not converged)")
        ax.plot(hand[:, 0], hand[:, 1], ls=ls, color=col, lw=1.6, label=lab)
        ax_v.plot(r["t"], r["speed"], ls=ls, color=col, lw=1.6, label=lab)
        for x in r["via_times"]:
            ax_v.axvline(x, ls=ls, color=col, lw=0.7, alpha=0.6)
    for p, name in ((c["start"], "S"), (c["via"], "V"), (c["end"], "E")):
        ax.plot(*p, "kD" if name == "V" else "ko", ms=6)
        ax.annotate(name, p, xytext=(5, 5), textcoords="offset points", fontweight="bold")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m), to the right")
    ax.set_ylabel("y (m), forward")
    ax.set_title("Fig. 5: hand path S–V–E (S start, V via point, E end)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax_v.set_xlabel("time (s)")
    ax_v.set_ylabel("tangential hand speed (m/s)")
    ax_v.set_title("Fig. 6: speed profile (vertical lines: via times)", fontsize="medium")
    ax_v.set_ylim(bottom=0)
    ax_v.grid(True, alpha=0.3)
    _legend_below(fig, ax, ncols=2)
    fig.suptitle(f"One via point, CTC, T = {c['duration']} s, initial via time {c['initial_time']} s")
    return fig


def fig7(d, fig=None):
    """Fig. 7: total cost and sd of Δt′ᵢ per via-time iteration, per run (two panels, log y, one legend below)."""
    fig, (ax, ax_s) = _figure(h=5.0, fig=fig)
    for k, r in enumerate(d["runs"]):
        if r["key"] == "initial":
            continue
        col = _COLOURS[k % len(_COLOURS)]
        lab = r["label"] + ("" if r["converged"] else " (not converged)")
        ax.plot(np.arange(len(r["cost_history"])), r["cost_history"], "-o", ms=3, color=col, label=lab)
        ax_s.plot(np.arange(len(r["dt_std_history"])), _positive(r["dt_std_history"]), "-o", ms=3, color=col, label=lab)
    ax.set_yscale("log")
    ax.set_ylabel(f"total cost ({_COST_UNITS})")
    ax.set_title("cost per iteration", fontsize="medium")
    ax_s.set_yscale("log")
    ax_s.set_ylabel("sd of Δt'ᵢ (N²·m²/s²)")
    ax_s.set_title("standard deviation of Δt'ᵢ (zero at the paper's fixed point)", fontsize="medium")
    for a in (ax, ax_s):
        a.set_xlabel("iteration (0 = initial via time)")
        a.grid(True, which="both", alpha=0.3)
        log_ticks(a)
    _legend_below(fig, ax, ncols=3)
    fig.suptitle("Fig. 7: convergence of the via-time optimization")
    return fig


def figure_makers(res: dict, handwriting_result=None) -> dict:
    """What makes each figure of :func:`reproduce_figures`, by file stem (nothing drawn yet)."""
    make = {
        "fig1_ep_vs_K": lambda: fig1(res["fig1"]),
        "fig2_ep_vs_iteration": lambda: fig2(res["fig2"]),
        "fig3_workspace": lambda: fig3(res["fig3"]),
        "fig4_ep_along": lambda: fig4(res["fig4"]),
        "fig5_6_via_path_speed": lambda: fig5_6(res["via"]),
        "fig7_via_convergence": lambda: fig7(res["via"]),
    }
    if handwriting_result is not None:
        hw = handwriting_result
        make["handwriting_extraction"] = lambda: build_extraction_figure(hw.extraction, title=f"{hw.name}: extraction")
        for stem, f in handwriting_figure_makers(hw).items():
            make[f"handwriting_{stem}"] = f
    return make


def reproduce_figures(res: dict, handwriting_result=None) -> dict:
    """The figures of a :func:`armtraj.reproduce.compute` result, by file stem (matplotlib Figures)."""
    return {stem: make() for stem, make in figure_makers(res, handwriting_result).items()}


#: report keys of the figure stems
REPORT_KEYS = {
    "fig1_ep_vs_K": "fig1",
    "fig2_ep_vs_iteration": "fig2",
    "fig3_workspace": "fig3",
    "fig4_ep_along": "fig4",
    "fig5_6_via_path_speed": "fig5_6",
    "fig7_via_convergence": "fig7",
}


def render_pngs(res: dict, handwriting_result=None, dpi: float | None = None, stems=None) -> dict:
    """PNG bytes by file name (``stem.png``), at ``dpi`` dots per inch (default 150).

    ``stems``: only these figures (default all of :func:`reproduce_figures`), each drawn on its
    own (``armtraj reproduce`` draws shares of them on several processes).
    """
    make = figure_makers(res, handwriting_result)
    stems = list(make if stems is None else stems)
    unknown = [stem for stem in stems if stem not in make]
    if unknown:
        raise InputError(f"stems: no figure {unknown[0]!r} in these results (expected some of {sorted(make)})")
    return {f"{stem}.png": png_bytes(make[stem](), dpi) for stem in stems}
