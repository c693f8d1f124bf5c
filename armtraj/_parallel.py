"""One way to run independent pieces of work in parallel: :func:`map_chunks`.

Used by :func:`armtraj.solve_many`, :func:`armtraj.analysis.compare.analyse`,
:func:`armtraj.analysis.handwriting.handwriting_experiment` and the
reproduction run. It applies a function to every item of a list, in this
process, over a pool of processes, or on a Dask cluster, and returns the
results in the order of the items whatever order the work finished in.

Backends
--------
``"serial"``
    In this process, item after item.
``"thread"``
    A :class:`concurrent.futures.ThreadPoolExecutor` with ``workers``
    threads (default: the machine's cores, never more than there are
    chunks), for work that releases the GIL: the solvers' compiled kernels
    do (``nogil``), so a batch of stacked movements runs on every core with
    nothing pickled and no process started. The Python parts of the work
    (building results) still take turns. An interrupted run returns at once;
    the chunks already running finish in the background (compiled code
    cannot be stopped) and their results are dropped.
``"process"``
    A :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
    processes (default: the machine's cores, never more than there are
    chunks).
``"dask"``
    :mod:`dask.distributed` (optional: ``pip install 'armtraj[distributed]'``):
    a local cluster of ``workers`` single-threaded worker processes by
    default, closed afterwards, or an existing scheduler given by
    ``scheduler`` (an address such as ``"tcp://10.0.0.5:8786"``, or a
    ``distributed.Client``, which is left open). The workers need armtraj
    installed.

Items go to the workers in chunks of ``chunk_size`` items, one task per
chunk, so that the task overhead stays small against the work. Inside a
worker (process or Dask) each chunk runs with single-threaded BLAS
(:func:`single_thread_blas`): the small dense matrices of the solvers are
slower with threads, and the workers already use every core.

Progress is ``False`` (nothing), ``True`` (a tqdm bar on stderr) or a
callable ``progress(done, total)``, called with the number of items done so
far each time some finish (after every item in serial runs, after every chunk
otherwise); the last call has ``done == total``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import numbers
import os
import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor, wait
from typing import Any, Callable, Iterable, Sequence

from threadpoolctl import ThreadpoolController
from tqdm import tqdm

from armtraj._errors import InputError, MissingDependencyError, require

__all__ = [
    "BACKENDS",
    "MissingDependencyError",
    "check_workers",
    "map_chunks",
    "pool_size",
    "resolve_workers",
    "single_thread_blas",
]

#: The backends of :func:`map_chunks`.
BACKENDS = ("serial", "thread", "process", "dask")


# -- BLAS threads ---------------------------------------------------------------------------

_controller = None
_blas_libraries: list = []
#: Per BLAS library, (get, set): its number of threads and the function that sets it.
_thread_api: list = []


def _blas_controller() -> ThreadpoolController:
    """The process's ``threadpoolctl.ThreadpoolController``, created at the first use
    (it scans the loaded libraries), its BLAS libraries in ``_blas_libraries`` and their thread
    functions in ``_thread_api`` (:func:`_thread_functions`).

    SciPy's BLAS, the one the compiled kernels call (through ``scipy.linalg.cython_blas``; NumPy's
    is another library), is loaded before the scan. The kernels would load it at their first call
    anyway, but inside the first :func:`single_thread_blas` block, after the scan: the first solve
    of a process then ran that BLAS on every core, and its answer differed in the last bits from
    every later solve's (tests/test_parallel.py)."""
    global _controller
    if _controller is None:
        import scipy.linalg.cython_blas  # noqa: F401  (loaded for the scan)

        _controller = ThreadpoolController()
        _blas_libraries[:] = _controller.select(user_api="blas").lib_controllers
        _thread_api[:] = [_thread_functions(lib) for lib in _blas_libraries]
    return _controller


def _thread_functions(lib) -> tuple:
    """(get, set) of one BLAS library's threads: for an OpenBLAS with its own threads (pthreads,
    the wheels' build) its C functions ``openblas_get_num_threads``/``openblas_set_num_threads``
    under the library's symbol names, as threadpoolctl finds them; for any other library (or a
    threadpoolctl that does not say) the controller's methods.

    The C functions take well under a microsecond; the controller's methods look the symbol up
    and, for OpenBLAS, decide which Python thread may set it, 2-4 µs a call and six calls a solve.
    They set the same process-wide number (threadpoolctl's rule lets one thread set it at a time;
    armtraj's thread pool sets it once for all its threads, whose solves then find one thread).
    """
    find = getattr(lib, "_get_symbol", None)
    if lib.internal_api == "openblas" and getattr(lib, "threading_layer", None) == "pthreads" and find:
        get, put = find("openblas_get_num_threads"), find("openblas_set_num_threads")
        if get is not None and put is not None:
            return get, put
    return lib.get_num_threads, lib.set_num_threads


class _OneThread:
    """The context manager :func:`single_thread_blas` returns (a class: a generator-based one cost
    2 µs more a solve)."""

    __slots__ = ("saved",)

    def __enter__(self) -> None:
        _blas_controller()
        saved = []
        for get, put in _thread_api:
            n = get()
            if n != 1:
                put(1)
                saved.append((put, n))
        self.saved = saved

    def __exit__(self, *exc) -> None:
        for put, n in self.saved:
            put(n)


def single_thread_blas() -> _OneThread:
    """Context manager: BLAS/LAPACK limited to one thread inside the block.

    The solvers' matrices are small (~100 x 400); multi-threaded BLAS spends
    more time synchronising than computing on them (10-100x slower when the
    other cores are busy, e.g. with other workers). The previous limits are
    restored on exit. Only the libraries that run more than one thread are
    set, each through its own thread functions (:func:`_thread_functions`:
    asking an OpenBLAS costs well under a microsecond; threadpoolctl's
    ``limit()`` took 20-50 µs and its per-library methods 2-4 µs a call, which
    every :func:`armtraj.solve` would pay).

    Examples
    --------
    >>> with single_thread_blas():
    ...     x = np.linalg.solve(A, b)                         # doctest: +SKIP
    """
    return _OneThread()


# -- validation -------------------------------------------------------------------------------


def _positive_int(name: str, value) -> int | None:
    if value is None:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(value)
        or int(value) != value
        or value < 1
    ):
        raise InputError(f"{name}: expected a positive integer, got {value!r}")
    return int(value)


def check_workers(workers: int | None) -> int | None:
    """``workers`` checked: a positive integer (returned as an int), or None (the caller's default)."""
    return _positive_int("workers", workers)


def resolve_workers(workers: int | None) -> int:
    """``workers`` checked (a positive integer), or the machine's cores if None."""
    n = check_workers(workers)
    return n if n is not None else (os.cpu_count() or 1)


def _check_progress(progress):
    if progress is None or progress is False or progress is True or callable(progress):
        return progress
    if type(progress).__module__ == "numpy" and type(progress).__name__ in ("bool", "bool_"):  # numpy.bool_
        return bool(progress)
    raise InputError(f"progress: expected True, False or a callable progress(done, total), got {progress!r}")


class _Progress:
    """Counts finished items and reports them to a tqdm bar or a callback."""

    def __init__(self, progress, total: int, desc: str, unit: str):
        self.done, self.total = 0, total
        self.progress, self.desc, self.unit = progress, desc, unit
        self.bar = self.callback = None
        self.started = False
        if callable(progress):
            self.callback = progress

    def start(self) -> None:
        """Show the bar (after a process pool has forked: tqdm runs a monitor thread)."""
        if not self.started:
            self.started = True
            if self.progress is True:
                self.bar = tqdm(total=self.total, desc=self.desc or None, unit=self.unit, dynamic_ncols=True)

    def advance(self, n: int) -> None:
        self.start()
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        if self.callback is not None:
            self.callback(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# -- the work of one task ---------------------------------------------------------------------


def _apply(fn, chunk: Sequence, batched: bool) -> list:
    if not batched:
        return [fn(x) for x in chunk]
    out = list(fn(list(chunk)))
    if len(out) != len(chunk):
        raise ValueError(
            f"map_chunks(batched=True): {getattr(fn, '__name__', fn)!r} returned {len(out)} "
            f"results for a chunk of {len(chunk)} items"
        )
    return out


def _worker_chunk(fn, chunk: Sequence, batched: bool) -> list:
    """One task in a worker: the chunk's results, with single-threaded BLAS."""
    with single_thread_blas():
        return _apply(fn, chunk, batched)


# -- map_chunks -------------------------------------------------------------------------------


def map_chunks(
    fn: Callable,
    items: Iterable,
    *,
    backend: str | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    scheduler: Any = None,
    progress: bool | Callable[[int, int], Any] = False,
    desc: str = "",
    unit: str = "item",
    batched: bool = False,
) -> list:
    """Apply ``fn`` to every item, serially, over processes or on Dask; results in input order.

    Parameters
    ----------
    fn : callable
        ``fn(item) -> result``; with ``batched=True``, ``fn(list_of_items) ->
        sequence of results``, one per item, in order (for work that is
        vectorised over a chunk). For the ``process`` and ``dask`` backends it
        must be picklable: a module-level function, or a
        :func:`functools.partial` of one.
    items : iterable
        The inputs (picklable for ``process`` and ``dask``).
    backend : {"serial", "thread", "process", "dask"}, optional
        Default ``"process"`` when more than one worker would get a chunk
        (``min(workers, number of chunks) > 1``), else ``"serial"``.
    workers : int, optional
        Threads (``thread``), processes (``process``), or worker processes of the local Dask cluster
        (``dask`` without ``scheduler``); default ``os.cpu_count()``. Never
        more are started than there are chunks. Ignored by ``serial``.
    chunk_size : int, optional
        Items per task; default ``ceil(len(items) / (4 * workers))``, about
        four tasks per worker. In a serial run it only groups the calls of a
        batched ``fn``.
    scheduler : str or distributed.Client, optional
        ``dask`` only: the address of a running scheduler or a client (left
        open); default a local cluster, closed afterwards.
    progress : bool or callable, default False
        True: a tqdm progress bar over the items (``desc``, ``unit``); a
        callable: ``progress(done, total)`` each time items finish (``done``
        items of ``total`` so far; ``done == total`` at the last call). It is
        not called for an empty input.
    desc, unit : str
        Label and unit of the progress bar.
    batched : bool, default False
        Call ``fn`` once per chunk with the list of its items.

    Returns
    -------
    list
        ``[fn(item) for item in items]``, in the order of ``items``.

    Raises
    ------
    InputError
        For an unknown backend, a workers or chunk_size that is not a
        positive integer, or a progress that is neither bool nor callable.
    MissingDependencyError
        For ``backend="dask"`` without dask.distributed installed (an
        :class:`ImportError` and an :class:`InputError`).
    Exception
        The first exception raised by ``fn`` (in a worker, re-raised here) or
        by the progress callback; the tasks not yet started are cancelled and
        the pool, or the cluster this call started, is shut down before it
        propagates.

    Examples
    --------
    >>> map_chunks(abs, [-2, 1, -3], backend="serial")
    [2, 1, 3]
    >>> map_chunks(math.sqrt, range(1000), workers=2, progress=True, desc="roots")   # doctest: +SKIP
    """
    items = list(items)
    backend, n_workers, size = _arguments(workers, chunk_size, backend)
    progress = _check_progress(progress)
    n = len(items)
    if n == 0:
        return []
    backend, size, pool = _plan(n, n_workers, size, backend)
    chunks = [items[i : i + size] for i in range(0, n, size)]
    tracker = _Progress(progress, n, desc, unit)
    try:
        if backend == "serial":
            return _serial(fn, chunks, batched, tracker)
        if backend == "thread":
            return _thread(fn, chunks, batched, pool, tracker)
        if backend == "process":
            return _process(fn, chunks, batched, pool, tracker)
        return _dask(fn, chunks, batched, scheduler, pool, tracker)
    finally:
        tracker.close()


def _arguments(workers, chunk_size, backend) -> tuple[str | None, int, int | None]:
    """(backend, workers, chunk size) of :func:`map_chunks` and :func:`pool_size`, checked:
    the backend one of :data:`BACKENDS` or None, the workers resolved (:func:`resolve_workers`)."""
    if backend is not None and backend not in BACKENDS:
        raise InputError(f"backend: unknown value {backend!r}; expected one of {', '.join(BACKENDS)}")
    return backend, resolve_workers(workers), _positive_int("chunk_size", chunk_size)


def _plan(n: int, n_workers: int, size: int | None, backend: str | None) -> tuple[str, int, int]:
    """(backend, chunk size, workers) :func:`map_chunks` runs n > 0 items on: the default chunk size
    (about four chunks a worker), the default backend (processes when more than one worker gets a
    chunk) and never more workers than chunks; workers 1 for ``serial``."""
    if size is None:
        size = max(1, math.ceil(n / (4 * n_workers)))
    pool = min(n_workers, math.ceil(n / size))
    if backend is None:
        backend = "process" if pool > 1 else "serial"
    return backend, size, 1 if backend == "serial" else pool


def pool_size(
    n_items: int, *, workers: int | None = None, chunk_size: int | None = None, backend: str | None = None
) -> int:
    """The workers (threads, processes or Dask workers) :func:`map_chunks` runs ``n_items`` items on,
    with the same arguments; 1 when it runs them in this process (or has none to run)."""
    backend, n_workers, size = _arguments(workers, chunk_size, backend)
    if int(n_items) <= 0:
        return 1
    return _plan(int(n_items), n_workers, size, backend)[2]


def _serial(fn, chunks, batched, tracker) -> list:
    tracker.start()
    results: list = []
    for chunk in chunks:
        if batched:
            results += _apply(fn, chunk, True)
            tracker.advance(len(chunk))
        else:
            for x in chunk:
                results.append(fn(x))
                tracker.advance(1)
    return results


def _worker_init() -> None:
    # Ctrl-C in a terminal reaches the whole process group: the parent stops the pool (and ends
    # its workers), so a worker ignores it instead of printing a KeyboardInterrupt traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A forked worker inherits the command's SIGTERM handler (which raises, to shut the command
    # down cleanly); when the parent terminates its workers, each must simply end, without a traceback.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _gather(index: dict, chunks, tracker) -> list:
    """The results of the futures ``index`` (future -> chunk number), in the chunks' order, taken
    as they finish (the earliest chunk's error raised first)."""
    parts: list = [None] * len(chunks)
    tracker.start()
    pending = set(index)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in sorted(done, key=index.__getitem__):
            parts[index[fut]] = fut.result()
            tracker.advance(len(chunks[index[fut]]))
    return [r for p in parts for r in p]


def _thread(fn, chunks, batched, n_threads, tracker) -> list:
    finished = False
    # one BLAS limit for the whole pool (threadpoolctl's limits are the process's, not a thread's)
    with single_thread_blas():
        pool = ThreadPoolExecutor(max_workers=n_threads)
        try:
            out = _gather({pool.submit(_apply, fn, c, batched): k for k, c in enumerate(chunks)}, chunks, tracker)
            finished = True
            return out
        finally:
            # an error, Ctrl-C or SIGTERM: queued chunks are dropped, and the caller does not wait
            # for the running ones (a thread cannot be stopped; they end on their own)
            pool.shutdown(wait=finished, cancel_futures=True)


def _process(fn, chunks, batched, n_procs, tracker) -> list:
    pool = ProcessPoolExecutor(max_workers=n_procs, initializer=_worker_init)
    finished = False
    try:
        out = _gather({pool.submit(_worker_chunk, fn, c, batched): k for k, c in enumerate(chunks)}, chunks, tracker)
        finished = True
        return out
    finally:
        if not finished:
            # an error, Ctrl-C or SIGTERM: stop now. Queued chunks are dropped below; the running
            # ones would hold the caller for as long as a chunk takes, so their workers are ended
            # (``_processes``: the executor's worker table, pid -> Process).
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(fn, chunks, batched, scheduler, n_workers, tracker) -> list:
    distributed = require("distributed", "distributed", "backend 'dask'")
    Client, LocalCluster, as_completed = distributed.Client, distributed.LocalCluster, distributed.as_completed
    own = cluster = None
    if scheduler is None:
        # silence_logs: workers that outlive a closing scheduler by a heartbeat log a
        # harmless error each; a user's own cluster keeps its own logging. The dashboard on a free
        # port (":0"): None still asks for 8787, and warns when another cluster holds it
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,
        )
        try:
            client = own = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    elif isinstance(scheduler, str):
        client = own = Client(scheduler)
    else:
        client = scheduler
    futures: list = []
    try:
        futures = [client.submit(_worker_chunk, fn, c, batched, pure=False) for c in chunks]
        tracker.start()
        index = {f.key: k for k, f in enumerate(futures)}
        parts: list = [None] * len(futures)
        for fut in as_completed(futures):
            k = index[fut.key]
            parts[k] = fut.result()
            tracker.advance(len(chunks[k]))
        return [r for p in parts for r in p]
    except BaseException:
        if own is None and futures:  # a user's client stays open: drop our tasks from it
            with contextlib.suppress(Exception):
                client.cancel(futures)
        raise
    finally:
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
