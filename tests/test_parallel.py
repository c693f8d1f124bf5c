"""armtraj._parallel.map_chunks: order, backends, progress, errors, BLAS threads, Dask."""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import sys
import time

import numpy as np
import pytest

from armtraj._errors import InputError
from armtraj._parallel import MissingDependencyError, map_chunks, single_thread_blas


# Module-level, so that the process pool can pickle them.


def _slow_square(x):
    time.sleep(0.02 * ((7 - x) % 4))  # later items often finish first
    return x * x


def _solve(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(30, 30)) + 30 * np.eye(30)
    return np.linalg.solve(a, rng.normal(size=30))


def _fail_on_five(x):
    if x == 5:
        raise ValueError(f"item {x} is bad")
    return x


def _pid(_):
    return os.getpid()


def _blas_threads(_):
    from threadpoolctl import threadpool_info

    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})


def _pair_sums(chunk):
    return [a + b for a, b in chunk]


def _drop_one(chunk):
    return chunk[1:]


@pytest.mark.parametrize(
    "backend,chunk",
    [("serial", None), ("serial", 3), ("thread", 1), ("thread", 3), ("process", 1), ("process", 3), ("process", None)],
)
def test_results_in_input_order(backend, chunk):
    items = list(range(11))
    out = map_chunks(_slow_square, items, backend=backend, workers=2, chunk_size=chunk)
    assert out == [x * x for x in items]


def test_serial_equals_process_bit_for_bit():
    seeds = list(range(12))
    a = map_chunks(_solve, seeds, backend="serial")
    b = map_chunks(_solve, seeds, backend="process", workers=2, chunk_size=2)
    assert len(a) == len(b) == len(seeds)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_serial_equals_thread_bit_for_bit():
    seeds = list(range(12))
    a = map_chunks(_solve, seeds, backend="serial")
    b = map_chunks(_solve, seeds, backend="thread", workers=2, chunk_size=2)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_threads_run_chunks_at_once_and_the_kernels_release_the_gil():
    """The thread backend runs its chunks at the same time (each waits at a barrier for the other:
    one after the other would break it), and is for work that releases the GIL, as the compiled
    kernels do."""
    import threading

    import armtraj
    from armtraj._solvers.kernels import compiled_functions

    barrier = threading.Barrier(2, timeout=60)

    def chunk(items):
        barrier.wait()
        res = armtraj.solve_many(
            "tc",
            start_angles=[(0.3, 1.6)] * len(items),
            end_angles=[(0.9, 1.2)] * len(items),
            durations=0.6,
            backend="serial",
        )
        return [r.cost for r in res]

    out = map_chunks(chunk, range(8), backend="thread", workers=2, chunk_size=4, batched=True)
    assert len(out) == 8 and len(set(out)) == 1
    assert all(f.targetoptions.get("nogil") for f in compiled_functions())


def test_batched_chunks():
    items = [(k, 10 * k) for k in range(7)]
    for backend in ("serial", "thread", "process"):
        assert map_chunks(_pair_sums, items, backend=backend, workers=2, chunk_size=3, batched=True) == [
            11 * k for k in range(7)
        ]
    with pytest.raises(ValueError, match="returned 2 results for a chunk of 3"):
        map_chunks(_drop_one, items, backend="serial", chunk_size=3, batched=True)


def test_default_backend_follows_workers_and_chunks():
    me = os.getpid()
    assert set(map_chunks(_pid, range(4), workers=1)) == {me}  # one worker: this process
    assert set(map_chunks(_pid, range(4), workers=4, chunk_size=4)) == {me}  # one chunk: this process
    pids = set(map_chunks(_pid, range(4), workers=2, chunk_size=1))
    assert me not in pids and 1 <= len(pids) <= 2
    assert map_chunks(_pid, [], workers=2) == []


def test_pool_size_is_what_map_chunks_runs_on():
    """pool_size says how many workers map_chunks uses with the same arguments: this process (1) for
    one worker, one chunk or serial; never more workers than chunks."""
    from armtraj._parallel import pool_size

    me = os.getpid()
    for kw in (dict(workers=1), dict(workers=4, chunk_size=4), dict(workers=2, backend="serial")):
        assert pool_size(4, **kw) == 1 and set(map_chunks(_pid, range(4), **kw)) == {me}
    assert pool_size(4, workers=2, chunk_size=1) == 2
    assert pool_size(3, workers=8, chunk_size=1, backend="thread") == 3
    assert pool_size(100, workers=3) == 3  # the default chunk size: about four chunks a worker
    assert pool_size(0, workers=2) == 1
    with pytest.raises(InputError, match="workers"):
        pool_size(4, workers=0)


@pytest.mark.parametrize(
    "backend,chunk,expected_steps",
    [("serial", None, [1] * 7), ("serial", 3, [1] * 7), ("thread", 3, [3, 3, 1]), ("process", 3, [3, 3, 1])],
)
def test_progress_callback(backend, chunk, expected_steps):
    calls = []
    out = map_chunks(
        _slow_square,
        range(7),
        backend=backend,
        workers=2,
        chunk_size=chunk,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert out == [x * x for x in range(7)]
    assert all(total == 7 for _, total in calls)
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == 7
    steps = sorted(np.diff([0] + done).tolist())
    assert steps == sorted(expected_steps)  # one call per item (serial) or per chunk (process)


def test_progress_callback_batched_serial_counts_chunks():
    calls = []
    map_chunks(
        _pair_sums,
        [(1, 2)] * 5,
        backend="serial",
        chunk_size=2,
        batched=True,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls == [(2, 5), (4, 5), (5, 5)]


def test_progress_not_called_for_no_items():
    calls = []
    assert map_chunks(_slow_square, [], progress=lambda d, t: calls.append(d)) == []
    assert calls == []


def test_progress_bar_true_and_false(capsys):
    map_chunks(_slow_square, range(4), backend="serial", progress=True, desc="squares", unit="sq")
    err = capsys.readouterr().err
    assert "squares" in err and "4/4" in err and "sq" in err
    map_chunks(_slow_square, range(4), backend="process", workers=2, progress=True, desc="squares")
    assert "4/4" in capsys.readouterr().err
    map_chunks(_slow_square, range(4), backend="serial", progress=False, desc="squares")
    map_chunks(_slow_square, range(4), backend="serial", progress=np.bool_(False))
    assert capsys.readouterr().err == ""


def test_bad_arguments():
    with pytest.raises(InputError, match="backend: unknown value 'threads'"):
        map_chunks(abs, [1], backend="threads")
    assert map_chunks(abs, [-1, 2], workers=np.int64(2), chunk_size=np.int64(1), backend="serial") == [1, 2]
    for bad in (0, -1, 1.5, "2", True, float("nan"), float("inf")):
        with pytest.raises(InputError, match="workers: expected a positive integer"):
            map_chunks(abs, [1], workers=bad)
        with pytest.raises(InputError, match="chunk_size: expected a positive integer"):
            map_chunks(abs, [1], chunk_size=bad)
    with pytest.raises(InputError, match="progress: expected True, False or a callable"):
        map_chunks(abs, [1], progress="yes")


@pytest.mark.parametrize("backend,chunk", [("serial", None), ("thread", 1), ("process", 1), ("process", 4)])
def test_a_worker_error_propagates_and_the_pool_is_shut_down(backend, chunk):
    with pytest.raises(ValueError, match="item 5 is bad"):
        map_chunks(_fail_on_five, range(12), backend=backend, workers=2, chunk_size=chunk)
    assert multiprocessing.active_children() == []  # no worker left behind
    # and the next call works
    assert map_chunks(_fail_on_five, [1, 2], backend=backend, workers=2, chunk_size=1) == [1, 2]


def test_a_progress_callback_error_propagates():
    def boom(done, total):
        raise RuntimeError("callback failed")

    with pytest.raises(RuntimeError, match="callback failed"):
        map_chunks(_slow_square, range(4), backend="process", workers=2, chunk_size=1, progress=boom)
    assert multiprocessing.active_children() == []


def test_single_thread_blas_context_and_workers():
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas():
        return {i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}

    before = blas()
    with single_thread_blas():
        assert blas() <= {1}
    assert blas() == before
    for threads in map_chunks(_blas_threads, range(4), backend="process", workers=2, chunk_size=1):
        assert threads in ([], [1])


def test_single_thread_blas_leaves_a_single_threaded_blas_alone(monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from armtraj import _parallel

    def blas():
        return {i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}

    if not blas() - {1}:
        pytest.skip("BLAS runs one thread already: the outer block would not limit either")
    calls = []
    _parallel._blas_controller()
    counted = [(get, lambda n, put=put: calls.append(n) or put(n)) for get, put in _parallel._thread_api]
    monkeypatch.setattr(_parallel, "_thread_api", counted)
    with single_thread_blas():
        set_once = len(calls)
        with single_thread_blas():  # already one thread: not limited again
            assert blas() == {1}
        assert blas() == {1} and len(calls) == set_once > 0 and set(calls) == {1}
    assert blas() - {1} and len(calls) == 2 * set_once  # and restored


def test_single_thread_blas_uses_openblas_own_functions_or_the_controllers():
    """OpenBLAS with its own threads is set through its C functions, found by threadpoolctl under
    the library's symbol names; any other library through the controller's methods."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from armtraj import _parallel

    _parallel._blas_controller()
    for lib, (get, put) in zip(_parallel._blas_libraries, _parallel._thread_api, strict=True):
        assert get() == lib.get_num_threads()
        if lib.internal_api == "openblas" and lib.threading_layer == "pthreads":
            assert not hasattr(get, "__self__")  # the C function, not a bound method
        else:
            assert get == lib.get_num_threads and put == lib.set_num_threads

    class Other:
        internal_api, threading_layer = "mkl", "intel"

        def get_num_threads(self):
            return 3

        def set_num_threads(self, n):
            pass

    other = Other()
    get, put = _parallel._thread_functions(other)
    assert get() == 3 and put == other.set_num_threads
    assert threadpoolctl.threadpool_info()  # the scan still works beside it


def test_dask_missing_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'armtraj\[distributed\]'") as exc:
        map_chunks(abs, [1, -2], backend="dask")
    assert isinstance(exc.value, ImportError) and isinstance(exc.value, InputError)


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    import logging

    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.CRITICAL
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_dask_local_cluster_of_its_own():
    pytest.importorskip("distributed")
    calls = []
    items = [float(k) for k in range(9)]
    out = map_chunks(
        math.sqrt, items, backend="dask", workers=2, chunk_size=2, progress=lambda d, t: calls.append((d, t))
    )
    assert out == [math.sqrt(x) for x in items]
    assert calls[-1] == (9, 9) and len(calls) == 5


def test_dask_existing_client_and_address(dask_client):
    items = list(range(-5, 6))
    assert map_chunks(abs, items, backend="dask", scheduler=dask_client, chunk_size=3) == [abs(x) for x in items]
    addr = dask_client.scheduler.address
    assert map_chunks(abs, items, backend="dask", scheduler=addr, chunk_size=4) == [abs(x) for x in items]
    pairs = [(k, k) for k in range(5)]
    summed = map_chunks(
        functools.partial(map, sum), pairs, backend="dask", scheduler=dask_client, chunk_size=2, batched=True
    )
    assert summed == [2 * k for k in range(5)]
    assert dask_client.status == "running"  # a user's client is left open


def test_dask_worker_error_propagates(dask_client):
    with pytest.raises(ValueError, match="math domain error"):
        map_chunks(math.sqrt, [1.0, 4.0, -1.0, 9.0], backend="dask", scheduler=dask_client, chunk_size=1)
    assert dask_client.status == "running"
    assert map_chunks(math.sqrt, [4.0], backend="dask", scheduler=dask_client) == [2.0]


_BLAS_IN_THE_FIRST_BLOCK = """
import threadpoolctl, armtraj
from armtraj._parallel import single_thread_blas
with single_thread_blas():          # the first block of a process, before any kernel has run
    inside = {i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}
blas = [i for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]
print(len(blas), sorted(inside))
"""


def test_single_thread_blas_limits_the_blas_the_kernels_load_from_the_first_block():
    """The compiled kernels call SciPy's BLAS, which they load at their first call, inside the
    first block: single_thread_blas loads it before it scans, so that it limits it there too."""
    import subprocess
    import sys

    env = dict(os.environ, OPENBLAS_NUM_THREADS="2")
    res = subprocess.run(
        [sys.executable, "-c", _BLAS_IN_THE_FIRST_BLOCK], capture_output=True, text=True, timeout=300, env=env
    )
    assert res.returncode == 0, res.stderr[-2000:]
    n, inside = res.stdout.split(maxsplit=1)
    assert int(n) >= 2 and inside.strip() == "[1]"


_FIRST_AND_SECOND_SOLVE = """
import numpy as np, armtraj
def solve():    # the residual certificate's collocation polish runs dgemm on blocks of 656 x 80
    r = armtraj.solve_via("tc", (-0.15, 0.35), (0.20, 0.40), 0.77, [(0.05, 0.48)], via_times=[0.25],
                          options=armtraj.SolverOptions(certificate="residual"))
    return r.trajectory.derivatives(np.linspace(0.0, 0.77, 11), 2)
print(np.array_equal(solve(), solve()))
"""


def test_the_first_solve_of_a_process_is_the_same_bits_as_the_next():
    """Before SciPy's BLAS was loaded ahead of the scan, the first solve of a process ran it on every
    core, and this one ended 3e-13 away from the same solve repeated."""
    import subprocess
    import sys

    env = dict(os.environ, OPENBLAS_NUM_THREADS="2")
    res = subprocess.run(
        [sys.executable, "-c", _FIRST_AND_SECOND_SOLVE], capture_output=True, text=True, timeout=300, env=env
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["True"]


def test_pool_size_checks_its_arguments_as_map_chunks_does():
    from armtraj._parallel import pool_size

    for kw, match in (
        ({"backend": "cluster"}, "backend: unknown value 'cluster'"),
        ({"workers": 0}, "workers: expected a positive integer"),
        ({"chunk_size": 1.5}, "chunk_size: expected a positive integer"),
    ):
        for n in (0, 4):
            with pytest.raises(InputError, match=match):
                pool_size(n, **kw)
            with pytest.raises(InputError, match=match):
                map_chunks(abs, range(n), **kw)
