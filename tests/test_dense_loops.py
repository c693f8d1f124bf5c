"""The stacked kernel's compiled loops (armtraj/_solvers/kernels/_dense_loops.py)."""

import subprocess
import sys

import numpy as np
import pytest

from armtraj._model.arm import get_arm
from armtraj._solvers import kernels
from armtraj._solvers.kernels import _dense_loops as loops
from armtraj._solvers.kernels import _piecewise_loops as pl
from armtraj._solvers.kernels import stacked as st
from armtraj._solvers.problem import StackedProblems
from helpers import spd_solve_dot_form


def _stage(rng, n=3, K=8):
    ths = np.column_stack([rng.uniform(-0.5, 1.5, n), rng.uniform(0.3, 2.5, n)])
    thf = np.column_stack([rng.uniform(-0.5, 1.5, n), rng.uniform(0.3, 2.5, n)])
    B = np.broadcast_to(np.array([[0.8, 0.2], [0.2, 0.9]]), (n, 2, 2)).copy()
    B[1] *= 1.3
    s0 = np.zeros((n, 2, 2))
    s0[0, 0] = [0.3, -0.2]
    probs = StackedProblems(get_arm(None), "horizontal", rng.uniform(0.3, 1.0, n), ths, thf, B, s0, np.zeros((n, 2, 2)))
    return st.StackedStage(probs, np.arange(n), K)


def test_gradient_and_hessian_are_the_derivatives_of_the_cost(rng):
    """Central differences of the compiled cost against the compiled gradient, and of the gradient
    against the exact Hessian; the Gauss-Newton matrix is positive semi-definite."""
    stage = _stage(rng)
    U = rng.normal(0, 0.05, (3, 2, 9))
    cost, g, H = stage.derivatives(U)
    h = 1e-6
    for j in (0, 5, 13):
        E = np.zeros(18)
        E[j] = h
        E = E.reshape(2, 9)
        fd = (stage.cost(U + E) - stage.cost(U - E)) / (2 * h)
        np.testing.assert_allclose(fd, g[:, j], rtol=1e-6, atol=1e-9 * np.abs(g).max())
        gp = stage.derivatives(U + E, hessian=False)[1]
        gm = stage.derivatives(U - E, hessian=False)[1]
        np.testing.assert_allclose((gp - gm) / (2 * h), H[:, :, j], rtol=1e-5, atol=1e-7 * np.abs(H).max())
    np.testing.assert_array_equal(stage.cost(U), cost)
    assert np.allclose(H, H.transpose(0, 2, 1), rtol=0, atol=0)
    _, _, Hgn = stage.derivatives(U, gauss_newton=True)
    assert np.linalg.eigvalsh(Hgn).min() >= -1e-10 * np.abs(Hgn).max()


def test_spd_solve_solves_and_detects_indefinite_rows(rng):
    A = rng.normal(size=(3, 6, 6))
    H = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(6)
    H[1] -= 5 * np.eye(6)  # indefinite
    g = rng.normal(size=(3, 6))
    step, ok = _stage(rng).spd_solve(H, g)
    assert ok.tolist() == [True, False, True]
    for r in (0, 2):
        np.testing.assert_allclose(H[r] @ step[r], -g[r], rtol=1e-10, atol=1e-12)
    assert np.all(step[1] == 0)


@pytest.mark.parametrize("N", [3, 26, 42])
def test_spd_solve_has_the_bits_of_the_dot_product_form(rng, N):
    """The compiled factorization runs right-looking (its loops vectorize) but adds every entry's
    terms in the textbook order: the same bits as the dot-product form, which fused or reordered
    arithmetic (a fastmath flag) would break."""
    A = rng.normal(size=(N, N))
    H = (A @ A.T + 0.5 * np.eye(N)) * np.outer(s := rng.uniform(0.1, 10, N), s)
    H = 0.5 * (H + H.T)
    g = rng.normal(size=N)
    step, ok = _stage(rng).spd_solve(H[None], g[None])
    assert ok[0]
    np.testing.assert_array_equal(step[0], spd_solve_dot_form(H, g))


def test_states_have_the_bits_of_a_sum_per_entry(rng):
    """The joint states are summed eight at a time (independent chains); each still adds its
    terms in k order: the same bits as one sum per entry."""
    K = 12
    stage = _stage(rng, K=K)
    U = rng.normal(0, 0.05, (3, 2, K + 1))
    c, Tn, Q = stage.c, stage.Tn, stage.Q
    for r in range(3):
        q = np.empty((4, 2, Q.shape[1]))
        for n in range(4):
            for i in range(2):
                for m in range(Q.shape[1]):
                    z = 0.0
                    for k in range(K + 1):
                        z += U[r, i, k] * Q[n, m, k]
                    q[n, i, m] = c[r, n, i, m] + z * Tn[r, n]
        qc = np.empty((4, 2, 1, Q.shape[1]))
        loops._states(c, Tn, Q, U, r, qc)
        np.testing.assert_array_equal(qc[:, :, 0], q)


def test_compile_all_leaves_every_kernel_ready():
    kernels.compile_all()
    assert kernels.kernels_cached() is True
    assert all(f.signatures for f in kernels.compiled_functions())
    assert set(loops.LOOPS) | set(pl.LOOPS) <= set(kernels.compiled_functions())


_AFTER_COMPILE_ALL = """
import armtraj
from armtraj._solvers import kernels
kernels.compile_all()
before = {f: len(f.signatures) for f in kernels.compiled_functions()}
ends = dict(starts=[(-0.15, 0.30), (0.1, 0.4)], ends=[(0.20, 0.45), (-0.1, 0.5)], durations=0.6)
armtraj.solve("ctc", start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6)
armtraj.solve("tc", start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6, plane="sagittal")
armtraj.solve_many("ctc", viscosity="table", **ends)
armtraj.solve_many("ctc", **ends)
armtraj.solve_via("ctc", start=(-0.1, 0.35), end=(0.2, 0.45), via=[(0.05, 0.5), (0.12, 0.42)], duration=1.2)
armtraj.solve_via("ctc", start=(-0.1, 0.35), end=(0.2, 0.45), via=[(0.05, 0.5)], duration=1.0, times="optimal")
armtraj.solve("ctc", start=(-0.15, 0.30), end=(0.20, 0.45), duration=0.6,
              options=armtraj.SolverOptions(certificate="residual"))
print(sorted(f.__name__ for f, n in before.items() if len(f.signatures) > n))
"""


def test_solves_after_compile_all_compile_nothing():
    """compile_all compiles the very specializations the solvers call (read-only tables included):
    in a fresh process, solves of every stacked kind after it add no signature, so nothing
    compiles inside a solve after ``armtraj warmup``."""
    res = subprocess.run([sys.executable, "-c", _AFTER_COMPILE_ALL], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "[]"


@pytest.mark.parametrize("K", [4, 12])
def test_one_row_equals_the_same_row_in_a_batch(rng, K):
    """Rows are independent: a movement solved alone or inside a batch gets the same numbers."""
    stage = _stage(rng, K=K)
    U = rng.normal(0, 0.05, (3, 2, K + 1))
    c, g, H = stage.derivatives(U)
    c1, g1, H1 = stage.sub([1]).derivatives(U[1:2])
    np.testing.assert_array_equal(c1, c[1:2])
    np.testing.assert_array_equal(g1, g[1:2])
    np.testing.assert_array_equal(H1, H[1:2])


def test_the_helpers_and_the_driver_share_one_specialization_of_what_both_call():
    """kernels.compile_all compiles the helpers (batched SPD solve, mean |τ|) in a second process
    while this one compiles the driver: safe only because the functions both call are compiled
    with one signature (two processes adding different signatures to one cache index at once
    could lose one). After compile_all each has one entry in Numba's cache."""
    from armtraj._model import viscosity

    kernels.compile_all()
    shared = (loops._mean_abs_torque_row, loops._spd_solve_row, loops._cholesky, viscosity._abs_integrals)
    if not all(hasattr(f, "_cache") for f in shared):
        pytest.skip("Numba's JIT is disabled")
    for f in shared:
        index = f._cache._cache_file._load_index()
        assert len(index) == 1, (f.__name__, list(index))
