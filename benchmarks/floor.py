"""The arithmetic floor of a point-to-point solve, and the solve with the core's Python loops.

Two yardsticks for ``bench_solvers.py``, measured in the same run as the solves they judge:

*floor*
    The floating-point operations one cost-certified point-to-point solve performs, counted
    from the work the solver does (which derivatives, Hessians, Cholesky factorizations and cost
    evaluations, at which basis size: recorded by running the solve through the core's batched
    reference loops with counting stages), divided by the machine's measured rate (a
    single-threaded BLAS matrix product, the best this machine does on dense double arithmetic).
    Flops per quadrature node of the generated expressions are counted from their source (every
    +, -, *, / and power is one; sin and cos count 20).
*python loops*
    The same solve with the Newton loop and the Gomi–Osu fixed point run by the core's batched
    Python loops around the compiled derivatives (what a solve did before they were compiled):
    ``python_loops()`` switches the compiled ones off for the duration of a ``with``.
"""

from __future__ import annotations

import ast
import contextlib
import inspect
import time

import numpy as np
from threadpoolctl import threadpool_limits

from armtraj._basis._generated import euler_poisson as gen
from armtraj._solvers.kernels import stacked as st
from armtraj._solvers.problem import lean_nodes

__all__ = ["python_loops", "count_flops", "machine_gflops", "expression_flops"]


def expression_flops(fn) -> int:
    """Flops per node of a generated ``*_loop`` function: the arithmetic inside its loop over nodes."""
    tree = ast.parse(inspect.getsource(fn))
    inner = [n for n in ast.walk(tree) if isinstance(n, ast.For)][-1]  # the loop over the nodes
    flops = 0
    for node in ast.walk(inner):
        if isinstance(node, ast.BinOp):
            flops += 1
        elif isinstance(node, ast.Call):
            flops += 20
    return flops


GALERKIN = expression_flops(gen.galerkin_point_loop)
TAUDOT = expression_flops(gen.taudot_loop)
TAUDOT_GRAD = expression_flops(gen.taudot_grad_loop)


def _derivative_flops(K: int, hessian: bool, gauss_newton: bool) -> float:
    K1, M = K + 1, lean_nodes(K)
    N = 2 * K1
    states = 2 * 4 * 2 * K1  # the series at a node: 8 sums of K1 terms
    grad = 8 * 6 + 2 * 4 * N  # y at the node, then its share of the gradient
    if not hessian:
        return M * (states + TAUDOT + TAUDOT_GRAD + grad)
    expr = TAUDOT + TAUDOT_GRAD + 2 * 36 if gauss_newton else GALERKIN
    # W = P Q (8 x N) and the upper triangle of the rank-8 update, both as multiply-adds
    assembly = 2 * (8 * 2 * 4 * K1) + 2 * 4 * N * (N + 1) // 2
    return M * (states + expr + grad + assembly)


def _cholesky_flops(N: int) -> float:
    return N**3 / 3 + 2 * N**2 + 2 * N**2  # factorization, scaling, two triangular solves


def _cost_flops(K: int) -> float:
    return lean_nodes(K) * (2 * 4 * 2 * (K + 1) + TAUDOT + 4)


def _mean_torque_flops(K: int) -> float:
    """Mean |τ| of one movement: angles, velocities and accelerations at the 768 panel nodes, the
    torques (3 sin/cos), and the Lobatto sums (the root finding of panels with a sign change not counted)."""
    nodes = st._PANEL_S.size
    return nodes * (2 * 3 * 2 * (6 + K + 1) + 3 * 20 + 30 + 2 * 2)


class _Counting:
    """Wraps StackedStage's cost, derivatives and spd_solve and the kernel's mean |τ| to add up their flops."""

    def __init__(self):
        self.flops = 0.0
        self._saved = {}

    def __enter__(self):
        cls = st.StackedStage
        self._saved = {k: getattr(cls, k) for k in ("cost", "derivatives", "spd_solve")}
        counter = self
        cost, derivatives, spd_solve = (self._saved[k] for k in ("cost", "derivatives", "spd_solve"))

        def counted_cost(stage, U):
            counter.flops += len(U) * _cost_flops(stage.K)
            return cost(stage, U)

        def counted_derivatives(stage, U, hessian=True, gauss_newton=False):
            counter.flops += len(U) * _derivative_flops(stage.K, hessian, gauss_newton)
            return derivatives(stage, U, hessian, gauss_newton)

        def counted_solve(stage, H, g):
            counter.flops += len(g) * _cholesky_flops(np.shape(g)[-1])
            return spd_solve(stage, H, g)

        cls.cost, cls.derivatives, cls.spd_solve = counted_cost, counted_derivatives, counted_solve
        mean_abs_torque = self._mean = st.StackedKernel.mean_abs_torque

        def counted_mean(kernel, idx, U, K):
            counter.flops += len(idx) * _mean_torque_flops(K)
            return mean_abs_torque(kernel, idx, U, K)

        st.StackedKernel.mean_abs_torque = counted_mean
        return self

    def __exit__(self, *exc):
        for k, v in self._saved.items():
            setattr(st.StackedStage, k, v)
        st.StackedKernel.mean_abs_torque = self._mean


@contextlib.contextmanager
def python_loops():
    """Within: the stacked kernel's certificate, Newton loop and Gomi–Osu fixed point run by the core's
    Python loops (over the compiled cost, derivatives and solves)."""
    certify, newton = st.StackedKernel.certify, st.StackedStage.newton
    del st.StackedKernel.certify, st.StackedStage.newton
    try:
        yield
    finally:
        st.StackedKernel.certify, st.StackedStage.newton = certify, newton


def count_flops(solve) -> float:
    """Flops of ``solve()`` (a call of a point-to-point torque-change solve), counted as described above."""
    with python_loops(), _Counting() as c:
        solve()
    return c.flops


def machine_gflops(n: int = 384, repeat: int = 9) -> float:
    """The machine's rate on dense double arithmetic: a single-threaded n x n matrix product (GFLOP/s)."""
    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)), rng.random((n, n))
    with threadpool_limits(1):
        a @ b
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            a @ b
            ts.append(time.perf_counter() - t0)
    return 2 * n**3 / min(ts) / 1e9
