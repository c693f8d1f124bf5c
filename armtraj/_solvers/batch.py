"""Many movements at once: :func:`solve_many`, vectorised, over the machine's cores, or on Dask.

Two ways to solve a batch, chosen by what the movements need:

*together* (torque change and commanded torque change, with
    ``SolverOptions(certificate="cost")``): all movements of a chunk go through
    the solver core (:func:`armtraj._solvers.core.certify_cost`) on the stacked
    kernel (:mod:`armtraj._solvers.kernels.stacked`): one Newton iteration for
    all of them, the generated expressions evaluated once on arrays of shape
    (movements, quadrature points) and the Hessians assembled in one matrix
    product. This is what makes workspace sweeps fast (docs/benchmarks.md).
    :func:`armtraj.solve` runs the same driver and kernel with one movement, so
    batch and one-by-one results agree to rounding with a constant B (the
    matrix products may sum in another order; tested to 1e-12), and within the
    fixed-point tolerance with the Gomi–Osu rule (tested to 1e-10 in the cost).
*one by one* (everything else, e.g. the Euler–Poisson residual certificate
    and the closed forms): each movement is solved by :func:`armtraj.solve`, so
    a batch gives exactly its results (tested).

Movements are sent to workers in chunks, so that task overhead stays small
against the solves.

Backends
--------
``"serial"`` (default for stacked batches)
    In this process.
``"process"`` (default for one-by-one batches of more than one movement when the machine has more than one core)
    A :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
    processes (default: the machine's cores).
``"dask"``
    :mod:`dask.distributed` (``pip install 'armtraj[distributed]'``): a local
    cluster by default, or an existing scheduler given by ``scheduler``
    (an address such as ``"tcp://10.0.0.5:8786"``, or a ``distributed.Client``).
    Workers need armtraj installed. See docs/batch.md for a workspace sweep on
    a cluster.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from armtraj._parallel import BACKENDS, map_chunks, resolve_workers, single_thread_blas
from armtraj._errors import ConvergenceError, InputError
from armtraj._model.arm import get_arm
from armtraj._basis.jacobi import hermite_weights
from armtraj._model.kinematics import ELBOW_RANGE, check_elbows, check_plane, inverse_kinematics
from armtraj._model.criteria import canonical_criterion, criterion_viscosity, solved_by_euler_poisson
from armtraj._solvers import frames
from armtraj._solvers.core import certify_cost
from armtraj._solvers.kernels.stacked import StackedKernel
from armtraj._solvers.options import SolverOptions, resolve_options
from armtraj._solvers.point_to_point import (
    LIMIT_SAMPLES,
    Deferred,
    SolveResult,
    _check_samples,
    check_state,
    cost_certified_result,
    solve,
)
from armtraj._solvers.problem import StackedProblems
from armtraj._trajectory import _uniform_tables
from armtraj._validate import shown

__all__ = ["solve_many", "BatchResult", "BACKENDS"]


@dataclass(frozen=True, eq=False, repr=False)
class BatchResult(Sequence):
    """The results of :func:`solve_many`: a sequence of :class:`~armtraj.SolveResult`, one per movement.

    Indexing, ``len``, iteration and ``list(batch)`` work as on the list this used to be;
    a slice is again a :class:`BatchResult`. Two tables summarise it:
    :meth:`to_dataframe` (one row per movement) and :meth:`samples_frame` (one row per
    sample of every movement). See docs/dataframes.md.

    Attributes
    ----------
    results : tuple of SolveResult
        In the order of the movements.
    """

    results: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "results", tuple(self.results))

    def __len__(self) -> int:
        return len(self.results)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return BatchResult(self.results[index])
        return self.results[index]

    def __iter__(self) -> Iterator[SolveResult]:
        return iter(self.results)

    def to_dataframe(self, long: bool = False):
        """A :class:`pandas.DataFrame` of the batch.

        Parameters
        ----------
        long : bool
            False (default): one row per movement with the columns ``movement`` (0, 1,
            ...), ``criterion``, ``plane``, ``duration_s``; the postures
            ``start_shoulder_rad``, ``start_elbow_rad``, ``end_shoulder_rad``,
            ``end_elbow_rad`` and hand positions ``start_x_m``, ``start_y_m``,
            ``end_x_m``, ``end_y_m`` (``z`` in the sagittal plane) at t = 0 and T;
            ``cost`` (units in ``df.attrs["units"]["cost"]``), ``status``, ``converged``,
            ``K`` (nullable integer: missing for closed forms), ``iterations``,
            ``viscosity_iterations``, ``within_joint_limits``, ``solve_time_s``.
            True: :meth:`samples_frame`.

        Returns
        -------
        pandas.DataFrame
            (n_movements, 20), or (n_movements × n_samples, 19) with ``long=True``.
        """
        return frames.batch_samples_frame(self.results) if long else frames.batch_frame(self.results)

    def samples_frame(self):
        """Every movement's samples (the columns of :meth:`SolveResult.to_dataframe`) in one
        long frame, with a ``movement`` column first.

        Returns
        -------
        pandas.DataFrame
            Shape (n_movements × n_samples, 19).
        """
        return frames.batch_samples_frame(self.results)

    def to_dict(self, orient: str = "document") -> Any:
        """Plain Python values (for :func:`json.dumps` and pandas).

        ``orient="document"`` (default): ``{"criterion", "plane", "n_movements",
        "results": [SolveResult.to_dict() per movement]}``; ``"list"`` or ``"records"``:
        the table of :meth:`to_dataframe` as ``{column: list}`` or ``[{column: value}]``.
        """
        if frames.check_orient(orient) != "document":
            return frames.frame_dict(self.to_dataframe(), orient)
        crits = sorted({r.criterion for r in self.results})
        return {
            "criterion": crits[0] if len(crits) == 1 else crits,
            "plane": self.results[0].plane if self.results else None,
            "n_movements": len(self.results),
            "results": [r.to_dict() for r in self.results],
        }

    def __repr__(self) -> str:
        return frames.batch_repr(self.results)

    def _repr_html_(self) -> str:
        return frames.batch_html(self.results)


def _as_pairs(name, value, n=None):
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and a.shape == (2,) and n is not None:
        a = np.broadcast_to(a, (n, 2))
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f"{name}: expected an (n, 2) array, got shape {a.shape}")
    if n is not None and len(a) != n:
        raise InputError(f"{name}: expected {n} rows (one per movement), got {len(a)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected finite numbers")
    return np.array(a)


def _jobs(criterion, starts, ends, durations, start_angles, end_angles):
    """The movements, validated: (keys, a, b, d), ``keys`` the keywords of :func:`solve` that ``a`` and ``b``
    (n, 2) are (angles or hand positions), ``d`` (n,) the durations."""
    if (start_angles is None) != (end_angles is None):
        raise InputError("start_angles and end_angles must be given together")
    if start_angles is not None:
        if starts is not None or ends is not None:
            raise InputError("give either starts/ends hand positions or start_angles/end_angles, not both")
        a = _as_pairs("start_angles", start_angles)
        b = _as_pairs("end_angles", end_angles, len(a))
        keys = ("start_angles", "end_angles")
    else:
        if starts is None or ends is None:
            raise InputError("starts and ends hand positions (m) are required (or start_angles/end_angles in rad)")
        a = _as_pairs("starts", starts)
        b = _as_pairs("ends", ends, len(a))
        keys = ("start", "end")
    n = len(a)
    d = np.asarray(durations, dtype=float)
    if d.ndim == 0:
        d = np.full(n, float(d))
    if d.shape != (n,):
        raise InputError(f"durations: expected one duration or {n} (one per movement), got shape {d.shape}")
    return keys, a, b, d


def _job_dicts(keys, a, b, d) -> list:
    """One job per movement solved one by one: the keywords of :func:`solve` and its index."""
    return [{keys[0]: a[k], keys[1]: b[k], "duration": float(d[k]), "index": k} for k in range(len(a))]


def _job_rows(a, b, d) -> list:
    """One job per movement solved together: a row (a₀, a₁, b₀, b₁, duration, index) of one array (a
    chunk gathers its rows with one ``np.array``; the numbers are the movements' own)."""
    return list(np.concatenate([a, b, d[:, None], np.arange(len(a), dtype=float)[:, None]], axis=1))


# the keywords of armtraj.solve that apply to every movement of a batch
SOLVE_OPTIONS = ("plane", "arm", "viscosity", "method", "basis_size", "start_state", "end_state", "samples", "options")


def batched(crit: str, opts: SolverOptions) -> bool:
    """True when movements of this criterion and options go through the core together (stacked kernel).

    The cost certificate's level loop runs on many movements at once; the
    residual certificate and the closed forms are solved movement by movement.
    """
    return solved_by_euler_poisson(crit) and opts.certificate == "cost"


def batch_results(crit, plane, arm, T, ths, thf, ps, pf, s0, s1, kind, B, opts, samples) -> list:
    """SolveResults of point-to-point tc/ctc movements, solved together by the core.

    ``T`` (n,), ``ths``/``thf`` (n, 2) rad, ``ps``/``pf`` (n, 2) m (not used; None will do), ``s0``/``s1``
    (n, 2, 2) end states; ``kind``, ``B`` the viscosity (``"gomi-osu"`` or a
    constant (2, 2)). :func:`armtraj._solvers.core.certify_cost` on the stacked
    kernel; the joint-limit verdicts of all movements are made at once when the first is read
    (:class:`_Verdicts`), and the samples of each result from its trajectory when first read
    (:class:`LazySamples`). Each result's ``solve_time_s`` is the batch's wall time over n.
    """
    t0 = time.perf_counter()
    n = len(T)
    gomi = kind == "gomi-osu"
    B = np.zeros((2, 2)) if B is None else np.asarray(B, float)
    probs = StackedProblems(arm, plane, np.asarray(T, float), ths, thf, np.broadcast_to(B, (n, 2, 2)), s0, s1)
    outcomes = certify_cost(StackedKernel(probs), opts, gomi)
    t_solve = time.perf_counter() - t0
    verdicts = _Verdicts(probs, outcomes)
    elapsed = time.perf_counter() - t0
    solve_s, total_s = t_solve / n, elapsed / n
    out = []
    for j, (o, d) in enumerate(zip(outcomes, probs.T.tolist(), strict=True)):
        limits = Deferred(functools.partial(verdicts.row, j), _LIMIT_FIELDS)
        out.append(
            cost_certified_result(
                o, opts, crit, plane, arm, d, total_s, {"solve": solve_s, "total": total_s}, limits, limits, samples
            )
        )
    return out


_LIMIT_FIELDS = ("elbow_range", "within_joint_limits")


class _Verdicts:
    """The joint-limit verdicts of a batch's movements (:func:`_elbow_ranges`), made for all of them
    when the first is read: a batch whose results are only asked for costs does not pay for them
    (13 µs a movement), and one that reads them all (a table of the batch) pays once.

    Pickled with the verdicts made, without the movements (a result sent to another process, or
    saved, does not carry its whole batch with it).
    """

    def __init__(self, probs: StackedProblems, outcomes: list):
        self.source: tuple | None = (probs, outcomes)
        self.made: tuple | None = None

    def _make(self) -> tuple:
        # the movements are kept (the results hold their trajectories anyway): two threads reading
        # verdicts at once then both make the same lists
        if self.made is None:
            assert self.source is not None
            self.made = _elbow_ranges(*self.source)
        return self.made

    def row(self, j: int) -> dict:
        """``elbow_range`` and ``within_joint_limits`` of movement j."""
        lo, hi, within = self._make()
        return {"elbow_range": (lo[j], hi[j]), "within_joint_limits": within[j]}

    def __getstate__(self) -> dict:
        return {"source": None, "made": self._make()}


def _elbow_ranges(probs: StackedProblems, outcomes) -> tuple[list, list, list]:
    """Per movement: smallest and largest elbow angle (rad) on ``LIMIT_SAMPLES`` uniform samples, and
    whether it stays inside the elbow's range, as ``SolveResult`` holds them (floats, bools).

    The angles of every movement of one basis size come from one evaluation, and the verdict is
    :func:`armtraj._model.kinematics.elbow_range`'s (strictly inside ``ELBOW_RANGE``) for all at once.
    """
    n = len(outcomes)
    lo, hi = np.empty(n), np.empty(n)
    Ks = np.array([o.K for o in outcomes])
    for K in np.unique(Ks):
        rows = np.nonzero(Ks == K)[0]
        elbow = _uniform_elbows(probs, rows, np.stack([outcomes[r].coeffs.T for r in rows]))
        lo[rows], hi[rows] = elbow.min(axis=1), elbow.max(axis=1)
    within = (ELBOW_RANGE[0] < lo) & (hi < ELBOW_RANGE[1])
    return lo.tolist(), hi.tolist(), within.tolist()


def _uniform_elbows(probs: StackedProblems, rows, U) -> np.ndarray:
    """Elbow angles (b, LIMIT_SAMPLES) of movements ``rows`` with coefficients U (b, 2, K+1) at uniform times, rad.

    ``sample(probs, rows, U, s, 0)[0][..., 1]`` (``s`` the uniform times), bit for bit: the same
    Hermite weights, tables and matrix products (:func:`armtraj._basis.jacobi.series_derivatives`
    with order 0) for both joints, of which the elbow's row is read without making the rest
    (the times h⁰ = 1 and the reordering of the samples).
    """
    b, K1 = len(rows), U.shape[-1]
    _, (Hb, Q) = _uniform_tables(LIMIT_SAMPLES, 0, K1 - 1)
    start = np.concatenate([probs.theta_start[rows][:, None], probs.start_state[rows]], axis=1)
    end = np.concatenate([probs.theta_end[rows][:, None], probs.end_state[rows]], axis=1)
    w = hermite_weights(start, end, probs.T[rows])  # (b, 6, 2)
    x = w.transpose(0, 2, 1).reshape(2 * b, 6) @ Hb.T
    y = np.ascontiguousarray(U, float).reshape(2 * b, K1) @ Q.T
    y += x  # (Jacobi part) + (Hermite part), in place
    return y.reshape(b, 2, -1)[:, 1]


def _batch_setup(criterion, options: dict):
    """The validated common inputs of a batch, if its movements are solved together; else None."""
    unknown = sorted(set(options) - set(SOLVE_OPTIONS))
    if unknown:
        raise InputError(
            f"solve_many: unknown option(s) {', '.join(unknown)}; "
            f"expected keywords of armtraj.solve: {', '.join(sorted(SOLVE_OPTIONS))}"
        )
    crit = canonical_criterion(criterion)
    arm = get_arm(options.get("arm"))
    opts = resolve_options(options.get("options"), options.get("method"), options.get("basis_size"))
    kind, B = criterion_viscosity(crit, options.get("viscosity"), arm)
    if not batched(crit, opts):
        return None
    return dict(
        crit=crit,
        plane=check_plane(options.get("plane", "horizontal")),
        arm=arm,
        kind=kind,
        B=B,
        opts=opts,
        samples=_check_samples(options.get("samples", 101)),
        s0=check_state("start_state", options.get("start_state")),
        s1=check_state("end_state", options.get("end_state")),
    )


def _batch_chunk(setup, jobs, throw):
    """Solve a chunk of movements together (see :func:`batch_results`); validates the rows
    (:func:`_job_rows`; ``setup["angles"]``: they hold angles, else hand positions)."""
    arm, plane = setup["arm"], setup["plane"]
    rows = np.array(jobs)  # (n, 6); the columns are copied out, contiguous
    n = len(rows)
    T = rows[:, 4].copy()
    bad = np.nonzero(~(np.isfinite(T) & (T > 0)))[0]
    if len(bad):
        raise InputError(
            f"durations: expected positive finite times (s), got {shown(T[bad[0]])} for movement {int(rows[bad[0], 5])}"
        )
    a, b = rows[:, 0:2].copy(), rows[:, 2:4].copy()
    if setup["angles"]:
        labels = rows[:, 5].astype(int).tolist()
        ths = check_elbows(a, "start_angles", labels)
        thf = check_elbows(b, "end_angles", labels)
        ps = pf = None  # the hand positions: not needed by the solve or the results
    else:
        ps, pf = a, b
        ths, thf = inverse_kinematics(arm, ps, plane, "starts"), inverse_kinematics(arm, pf, plane, "ends")
    s0 = np.broadcast_to(setup["s0"], (n, 2, 2))
    s1 = np.broadcast_to(setup["s1"], (n, 2, 2))
    with single_thread_blas():
        results = batch_results(
            setup["crit"],
            plane,
            arm,
            T,
            ths,
            thf,
            ps,
            pf,
            s0,
            s1,
            setup["kind"],
            setup["B"],
            setup["opts"],
            setup["samples"],
        )
    if throw:
        for r in results:
            if not r.converged:
                raise ConvergenceError(f"{r.criterion} solve did not converge ({r.status}): {r.message}", r)
    return results


def _solve_chunk(criterion, jobs, options, setup=None):
    """One chunk's results; ``setup``: :func:`_batch_setup` of the options, validated once by
    :func:`solve_many` (None: the movements are solved one by one)."""
    if setup is not None:
        return _batch_chunk(setup, jobs, options.get("throw", False))
    return [solve(criterion, **{k: v for k, v in job.items() if k != "index"}, **options) for job in jobs]


#: Stacked batches of at least this many movements run on a thread per core by default.
_THREAD_BATCH = 32


def solve_many(
    criterion: str,
    starts=None,
    ends=None,
    durations=None,
    *,
    start_angles=None,
    end_angles=None,
    backend: str | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    scheduler: Any = None,
    progress: bool | Callable[[int, int], Any] = False,
    throw: bool = False,
    **options,
) -> BatchResult:
    """Solve many point-to-point movements of one criterion.

    Parameters
    ----------
    criterion : str
        As for :func:`armtraj.solve`.
    starts, ends : array_like (n, 2)
        Hand positions (m); or ``start_angles``, ``end_angles`` (n, 2) in rad.
        A single (2,) row for one side is used for every movement.
    durations : float or array_like (n,)
        Movement times (s): one for all, or one per movement.
    backend : {"serial", "thread", "process", "dask"}, optional
        Default: movements the stacked kernel solves together (the cost
        certificate, the default) run in this process, on one thread per core
        (``"thread"``: the compiled kernels release the GIL) when there are at
        least 32 of them and more than one core, else ``"serial"``; movements
        solved one by one (the residual certificate) over ``"process"`` when
        there is more than one movement and more than one core. The results
        are the same whichever backend runs them.
    workers : int, optional
        Threads (``thread``), processes (``process``) or local Dask workers
        (``dask`` without a scheduler); default the machine's cores.
    chunk_size : int, optional
        Movements per task; default about four tasks per worker (stacked
        batches: up to 2,000 movements per chunk, two chunks per thread).
    scheduler : str or distributed.Client, optional
        ``dask`` only: an existing scheduler's address or a client; default a
        local cluster, closed afterwards.
    progress : bool or callable
        True: a progress bar (tqdm) over the movements; a callable:
        ``progress(done, total)`` as chunks finish.
    throw : bool
        Default False: a movement that does not converge is returned with its
        status (``converged = False``) instead of stopping the batch; True
        raises the first :class:`ConvergenceError`.
    **options
        Keyword arguments of :func:`armtraj.solve` (``plane``, ``arm``,
        ``viscosity``, ``method``, ``basis_size``, ``options``, ``samples``, ...).

    Returns
    -------
    BatchResult
        A sequence of :class:`SolveResult` in the order of the movements (index
        and iterate it as a list), equal to one-by-one solves (to rounding for
        stacked batches, see the module notes), with
        :meth:`~BatchResult.to_dataframe` (one row per movement) and
        :meth:`~BatchResult.samples_frame` (one row per sample). A stacked
        result's ``solve_time_s`` is the chunk's wall time over its movements.

    Examples
    --------
    A workspace sweep of commanded-torque-change movements with the Table 1
    viscosity, certified by the cost (the fast path):

    >>> opts = armtraj.SolverOptions(certificate="cost")
    >>> res = armtraj.solve_many("ctc", starts, ends, durations, viscosity="table",
    ...                          options=opts)                      # doctest: +SKIP
    """
    canonical_criterion(criterion)
    keys, a, b, d = _jobs(criterion, starts, ends, durations, start_angles, end_angles)
    options = dict(options, throw=throw)
    n = len(a)
    if n == 0:
        return BatchResult(())
    setup = _batch_setup(criterion, {k: v for k, v in options.items() if k != "throw"})
    if setup is None:
        jobs = _job_dicts(keys, a, b, d)
    else:
        setup["angles"] = keys[0] == "start_angles"
        jobs = _job_rows(a, b, d)
    if backend is None:
        # stacked movements are solved in this process (a pool pays off only for per-movement solves),
        # on every core when the batch is large enough to pay for the threads
        threads = n >= _THREAD_BATCH and resolve_workers(workers) > 1
        backend = ("thread" if threads else "serial") if setup is not None else None
    if chunk_size is None and setup is not None and backend == "serial":
        chunk_size = min(n, 2000)
    if chunk_size is None and setup is not None and backend == "thread":
        # two chunks per thread: the movements differ in cost, and a thread that is done takes the next
        chunk_size = min(2000, -(-n // (2 * resolve_workers(workers))))
    return BatchResult(
        tuple(
            map_chunks(
                functools.partial(_solve_chunk, criterion, options=options, setup=setup),
                jobs,
                backend=backend,
                workers=workers,
                chunk_size=chunk_size,
                scheduler=scheduler,
                progress=progress,
                desc=f"solve_many {criterion}",
                unit="movement",
                batched=True,
            )
        )
    )
