"""The reproduction as one call: compute (:func:`armtraj.reproduce.compute.run`), draw
(:func:`armtraj.plotting.reproduce.render_pngs`), write (PNGs, ``report.md``, ``results.json``).

:func:`run_reproduce` is what ``armtraj reproduce`` runs. It prints nothing:
progress goes to a callback, problems are raised as :class:`~armtraj.InputError`.
Every file is written at the end, together and atomically
(:func:`armtraj.io.results.write_files`); nothing is written if a step fails.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from typing import Callable

from armtraj._errors import InputError, MissingDependencyError
from armtraj._parallel import map_chunks
from armtraj.io.results import check_out_dir, json_text, make_out_dir, write_files
from armtraj.plotting.reproduce import REPORT_KEYS, figure_makers, render_pngs
from armtraj.plotting.solve import require_matplotlib
from armtraj.reproduce.compute import SIZES, Size, report_markdown, run, work_units

__all__ = ["run_reproduce", "resolve_size", "Progress"]

#: ``progress(stage, n, total)``: ``n`` units of work of ``stage`` are done, out of ``total`` in all.
Progress = Callable[[str, int, int], None]


def resolve_size(size: Size | str = "quick", workers: int | None = None) -> Size:
    """The :class:`~armtraj.reproduce.compute.Size` of ``"quick"``, ``"full"`` or a Size, with ``workers`` if given."""
    if isinstance(size, str):
        if size not in SIZES:
            raise InputError(f"size: unknown value {size!r}; expected one of {', '.join(SIZES)} or a Size")
        size = SIZES[size]
    if workers is not None:
        size = dataclasses.replace(size, workers=workers)
    return size


def draw_figures(res: dict, handwriting_result=None, dpi: float | None = None, workers: int | None = None) -> dict:
    """:func:`~armtraj.plotting.reproduce.render_pngs` on ``workers`` processes (default one per
    core; 1: here), a contiguous share of the figures each: drawing them (Agg) is seconds of a
    quick run, and each figure is independent of the others. The bytes are the same either way."""
    stems = list(figure_makers(res, handwriting_result))
    n = max(1, min(len(stems), workers or os.cpu_count() or 1))
    shares = map_chunks(
        functools.partial(_draw, res, handwriting_result, dpi),
        stems,
        workers=n,
        chunk_size=-(-len(stems) // n),
        batched=True,
    )
    return dict(zip((f"{stem}.png" for stem in stems), shares, strict=True))


def _draw(res, handwriting_result, dpi, stems) -> list:
    """The PNG bytes of the figures ``stems``, in order (a task of :func:`draw_figures`)."""
    return list(render_pngs(res, handwriting_result, dpi, stems=stems).values())


def run_reproduce(
    out: str | os.PathLike,
    size: Size | str = "quick",
    progress: Progress | None = None,
    workers: int | None = None,
    name: str = "out",
    dpi: float | None = None,
) -> dict:
    """Compute, draw and write everything into the directory ``out``; return the results.

    Parameters
    ----------
    out : str or path-like
        Output directory, created if missing (its parent must exist). Receives
        the PNG figures, ``report.md`` and ``results.json``.
    size : Size or ``"quick"`` / ``"full"``
        How much is computed (:data:`armtraj.reproduce.compute.SIZES`).
    progress : callable, optional
        ``progress(stage, n, total)``, in units of
        :func:`~armtraj.reproduce.compute.work_units` (``total`` their sum): once
        with stage ``"start"`` and ``n = 0`` before the computations, after
        each ``n`` units of a stage (``"fig1"``, ``"table2"``, ...), and once
        with stage ``"figures"`` and ``n = 0`` when the computations are done
        and the drawing starts. None (or False): no reports.
    workers : int, optional
        Processes for Table 2's cases, the robustness grid and the handwriting sets (default: the size's).
    name : str
        How ``out`` is called in error messages (the command line passes ``--out``).

    Returns
    -------
    dict
        As in ``results.json`` (:func:`~armtraj.reproduce.compute.run`), the
        ``timings`` (s) completed with ``figures`` and ``total``, plus
        ``_files``: the sorted paths written.

    Raises
    ------
    InputError
        If ``out`` is not a usable directory (:func:`armtraj.io.results.check_out_dir`),
        matplotlib is missing, or a file cannot be written.
    """
    out_dir = check_out_dir(out, name)
    try:
        require_matplotlib()
    except MissingDependencyError as exc:
        raise MissingDependencyError(f"{name}: the figures {exc}") from None
    sz = resolve_size(size, workers)
    report = progress if callable(progress) else None
    tick = None
    if report is not None:
        total = sum(work_units(sz).values())

        def tick(stage, n=1):
            report(stage, n, total)

        report("start", 0, total)
    t0 = time.perf_counter()
    res = run(sz, progress=tick)
    if report is not None:
        report("figures", 0, total)
    hw = res.pop("_handwriting_result")
    t1 = time.perf_counter()
    pngs = draw_figures(res, hw, dpi, sz.workers)
    res["timings"]["figures"] = time.perf_counter() - t1
    res["timings"]["total"] = time.perf_counter() - t0
    figures = {REPORT_KEYS.get(fname[:-4], fname[:-4]): fname for fname in pngs}
    files = {str(out_dir / fname): data for fname, data in pngs.items()}
    files[str(out_dir / "report.md")] = report_markdown(res, figures)
    # provenance: the run size is the options of a reproduction (criteria, arm: per block)
    files[str(out_dir / "results.json")] = json_text(res, {"options": {"size": res["size"]}})
    make_out_dir(out_dir, name)
    write_files(files, name=name)
    res["_files"] = sorted(files)
    return res
