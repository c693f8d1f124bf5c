"""Many movements at once: :func:`solve_many`, in this process, over the machine's cores, or on Dask.

Every movement is solved by the same code as :func:`armtraj.solve`, so a
batch gives exactly the results of one-by-one solves (tested). Movements are
sent to workers in chunks, so that task overhead stays small against the
solves (a chunk of tens of movements is seconds of work).

Backends
--------
``"serial"``
    A loop in this process.
``"process"`` (default for more than one movement when the machine has more than one core)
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

import os
from typing import Any, Sequence

import numpy as np

from ._errors import InputError

__all__ = ["solve_many", "BACKENDS"]

BACKENDS = ("serial", "process", "dask")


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
    return [{keys[0]: a[k], keys[1]: b[k], "duration": float(d[k])} for k in range(n)]


def _solve_chunk(criterion, jobs, options):
    from ._solve import solve

    out = []
    for job in jobs:
        out.append(solve(criterion, **job, **options))
    return out


def _chunks(jobs, size):
    return [jobs[i:i + size] for i in range(0, len(jobs), size)]


def solve_many(criterion: str, starts=None, ends=None, durations=None, *, start_angles=None, end_angles=None,
               backend: str | None = None, workers: int | None = None, chunk_size: int | None = None,
               scheduler: Any = None, progress: bool = False, throw: bool = False,
               **options) -> list:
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
    backend : {"serial", "process", "dask"}, optional
        Default ``"process"`` when there is more than one movement and more
        than one core, else ``"serial"``.
    workers : int, optional
        Processes (``process``) or local Dask workers (``dask`` without a
        scheduler); default the machine's cores.
    chunk_size : int, optional
        Movements per task; default about four tasks per worker.
    scheduler : str or distributed.Client, optional
        ``dask`` only: an existing scheduler's address or a client; default a
        local cluster, closed afterwards.
    progress : bool
        Show a progress bar (tqdm) over the chunks.
    throw : bool
        Default False: a movement that does not converge is returned with its
        status (``converged = False``) instead of stopping the batch; True
        raises the first :class:`ConvergenceError`.
    **options
        Keyword arguments of :func:`armtraj.solve` (``plane``, ``arm``,
        ``viscosity``, ``method``, ``basis_size``, ``options``, ``samples``, ...).

    Returns
    -------
    list of SolveResult
        In the order of the movements; equal to one-by-one solves.
    """
    from ._solve import canonical_criterion

    canonical_criterion(criterion)
    jobs = _jobs(criterion, starts, ends, durations, start_angles, end_angles)
    options = dict(options, throw=throw)
    n = len(jobs)
    if n == 0:
        return []
    cores = os.cpu_count() or 1
    if backend is None:
        backend = "process" if n > 1 and cores > 1 else "serial"
    if backend not in BACKENDS:
        raise InputError(f"backend: unknown value {backend!r}; expected one of {', '.join(BACKENDS)}")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise InputError(f"workers: expected a positive integer, got {workers!r}")
    n_workers = int(workers) if workers else cores
    size = int(chunk_size) if chunk_size else max(1, -(-n // (4 * n_workers)))
    chunks = _chunks(jobs, size)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc=f"solve_many {criterion}", unit="movement")

    def tick(k):
        if bar is not None:
            bar.update(k)

    try:
        if backend == "serial":
            results = []
            for c in chunks:
                results += _solve_chunk(criterion, c, options)
                tick(len(c))
            return results
        if backend == "process":
            from concurrent.futures import ProcessPoolExecutor

            results = []
            with ProcessPoolExecutor(max_workers=min(n_workers, len(chunks))) as pool:
                for c, res in zip(chunks, pool.map(_solve_chunk, [criterion] * len(chunks), chunks,
                                                   [options] * len(chunks))):
                    results += res
                    tick(len(c))
            return results
        return _dask(criterion, chunks, options, scheduler, n_workers, tick)
    finally:
        if bar is not None:
            bar.close()


def _dask(criterion, chunks: Sequence, options, scheduler, n_workers, tick):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("backend 'dask' needs dask.distributed: pip install 'armtraj[distributed]'") from None
    own = None
    if scheduler is None:
        import logging

        # silence_logs: workers that outlive a closing scheduler by a heartbeat log a
        # harmless error each; a user's own cluster keeps its own logging
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL)
        client = own = Client(cluster)
    elif isinstance(scheduler, str):
        client = own = Client(scheduler)
    else:
        client = scheduler
    try:
        futures = [client.submit(_solve_chunk, criterion, c, options, pure=False) for c in chunks]
        index = {f.key: k for k, f in enumerate(futures)}
        parts: list = [None] * len(futures)
        for fut in as_completed(futures):
            parts[index[fut.key]] = fut.result()
            tick(len(parts[index[fut.key]]))
        return [r for p in parts for r in p]
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if scheduler is None and cluster is not None:
                cluster.close()
