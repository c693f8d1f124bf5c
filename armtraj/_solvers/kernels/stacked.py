r"""Many point-to-point torque-change problems solved together (stacked Galerkin–Newton).

The problems share the arm, the plane and the basis size K; durations,
postures, end states and (constant) viscosities differ. Each Newton iteration
makes one compiled call for all movements (spread over the cores for a large
batch), so the interpreter's cost per iteration does not grow with the batch.

Discretization
--------------
The unknowns of movement b are the Jacobi coefficients ``U[b, i, k]`` of
Eq. (15) (see :class:`armtraj._solvers.problem.Layout`, one segment). The cost is
the Gauss–Legendre quadrature with M = K + 10 nodes on [0, 1],

.. math::
    C_b(U) = \tfrac{T_b}{2} \sum_m w_m \sum_i \dot\tau_i(s_m; U_b)^2 ,

accurate to rounding for the K used here (the integrand is an entire
function of s; measured against 2K + 32 nodes: equal to 1e-14).

The certificate by basis enrichment that uses it is in :mod:`armtraj._solvers.core`.

Hessian assembly
----------------
With :math:`x_{(n,i)}(s_m) = T^{-n}(c_{n,i}(s_m) + \sum_k U_{ik} Q_k^{(n)}(s_m))`
the n-th time derivative of joint i,

.. math::
    H_{(i,k),(i',k')} = \sum_m T w_m \sum_{n,n'} T^{-n-n'}\, Q^{(n)}_k(s_m)\,
        P_{(n,i),(n',i')}(s_m)\, Q^{(n')}_{k'}(s_m),\qquad
    P = \sum_l \left(\nabla\dot\tau_l \nabla\dot\tau_l^\top + \dot\tau_l \nabla^2\dot\tau_l\right),

P the symmetric 8 x 8 point matrix (``galerkin_point`` of the generated
code). The cost, gradient, Hessian and the Cholesky solve are compiled loops over
the movements and the nodes (:mod:`armtraj._solvers.kernels._dense_loops`): one
call per task per Newton iteration for the whole batch, whatever its size.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armtraj._basis.jacobi import (
    basis,
    gauss_legendre,
    hermite_basis,
    hermite_weights,
    series_derivatives,
    series_tables,
)
from armtraj._model.dynamics import torque_constants
from armtraj._model.viscosity import panel_count, panel_times
from armtraj._solvers.kernels import _dense_loops as loops
from armtraj._solvers.problem import StackedProblems, generated_params, lean_nodes
from armtraj._trajectory import SpectralTrajectory

__all__ = ["StackedStage", "StackedKernel", "sample", "stacked_mean_abs_torque"]


@lru_cache(maxsize=64)
def gauss_tables(K: int, M: int):
    """At M Gauss–Legendre nodes on [0, 1]: nodes s (M,), weights w (M,), the Jacobi functions'
    derivatives 0..3 Q (4, M, K+1) and the Hermite functions' Hb (4, M, 6); C-contiguous and
    read-only, shared by every stage and layout of this size (both kernels)."""
    x, w = gauss_legendre(M)
    s, w = (x + 1) / 2, w / 2
    out = tuple(np.ascontiguousarray(a) for a in (s, w, basis(s, K, 3), hermite_basis(s, 3)))
    for arr in out:
        arr.setflags(write=False)
    return out


def _tables(K: int):
    """:func:`gauss_tables` at the cost certificate's K + 10 nodes (:func:`lean_nodes`)."""
    return gauss_tables(K, lean_nodes(K))


@lru_cache(maxsize=32)
def level_tables(sizes: tuple, panels: bool):
    """The basis tables of the sizes ``sizes`` for :func:`armtraj._solvers.kernels._dense_loops.certify_rows`.

    ``(sizes (L,), offsets (L + 1, 6), Q, Hb, w, Hp, Qp, half)``: of each size its :func:`_tables`' Q
    (4, M, K+1), Hb (4, M, 6), w (M,) and, with ``panels`` (the Gomi–Osu rule), its
    :func:`_panel_tables` Hp (3, 6, P·12), Qp (3, K+1, P·12) and half widths (P,) (P grows with K),
    each flattened and the sizes' concatenated, level l's at ``offsets[l]`` to ``offsets[l + 1]``;
    all read-only.
    """
    parts: list = [[], [], [], [], [], []]
    for K in sizes:
        _, w, Q, Hb = _tables(K)
        Hp, Qp, half = _panel_tables(K) if panels else (np.zeros(0), np.zeros(0), np.zeros(0))
        for part, a in zip(parts, (Q, Hb, w, Hp, Qp, half)):
            part.append(a.ravel())
    off = np.zeros((len(sizes) + 1, 6), np.int64)
    off[1:] = np.cumsum([[len(a) for a in level] for level in zip(*parts)], axis=0)
    out = (np.array(sizes, np.int64), off) + tuple(np.concatenate(p) for p in parts)
    for a in out:
        a.setflags(write=False)
    return out


def _knot_states(probs: StackedProblems, idx):
    """(start, end), each (b, 3, 2): angle, velocity and acceleration at the ends of movements idx."""
    start = np.concatenate([probs.theta_start[idx][:, None], probs.start_state[idx]], axis=1)
    end = np.concatenate([probs.theta_end[idx][:, None], probs.end_state[idx]], axis=1)
    return start, end


def _knots(probs: StackedProblems, idx) -> np.ndarray:
    """(b, 6, 2): angle, velocity and acceleration at the start, then at the end, of movements idx."""
    theta_start = probs.theta_start[idx]
    out = np.empty((len(theta_start), 6, 2))
    # filled in place: the same numbers as concatenating the pieces, without the three concatenations
    out[:, 0], out[:, 1:3], out[:, 3], out[:, 4:6] = (
        theta_start,
        probs.start_state[idx],
        probs.theta_end[idx],
        probs.end_state[idx],
    )
    return out


def _hermite_weights(probs: StackedProblems, idx) -> np.ndarray:
    """(b, 6, 2): the weights of the six quintic Hermite functions (ends' angles, T·velocities, T²·accelerations)."""
    return hermite_weights(*_knot_states(probs, idx), probs.T[idx])


def sample(probs: StackedProblems, idx, U, s, order: int = 2, tables=None) -> np.ndarray:
    """Joint-angle derivatives of movements idx at normalized times s, physical units.

    ``U`` (b, 2, K+1) Jacobi coefficients; returns (order + 1, b, len(s), 2):
    angles (rad), velocities (rad/s), ... ``tables``: :func:`series_tables` of s.
    """
    idx = np.asarray(idx)
    start, end = _knot_states(probs, idx)
    return series_derivatives(s, order, start, end, np.asarray(U).transpose(0, 2, 1), probs.T[idx], tables)


@lru_cache(maxsize=32)
def _panel_tables(K: int):
    """The Hermite (3, 6, P·12) and Jacobi (3, K+1, P·12) functions' derivatives 0..2 at the nodes of
    the :func:`~armtraj._model.viscosity.panel_count` (K) panels on [0, 1] (:func:`series_tables`;
    fixed for a whole solve), the nodes last, and the panels' half widths (P,); read-only."""
    s, half = panel_times([0.0, 1.0], panel_count(K))
    Hb, Q = series_tables(s.ravel(), 2, K)
    Hb = np.ascontiguousarray(Hb.reshape(3, -1, 6).transpose(0, 2, 1))
    Q = np.ascontiguousarray(Q.reshape(3, -1, K + 1).transpose(0, 2, 1))
    for a in (Hb, Q, half):
        a.setflags(write=False)
    return Hb, Q, half


#: The messages of :func:`armtraj._solvers.core.newton`, by the stop codes of the compiled loop.
_NEWTON_MESSAGES = {
    loops.CONVERGED: "Newton decrement below tolerance",
    loops.SINGULAR: "singular Gauss-Newton matrix",
    loops.LINE_SEARCH: "line search failed: no descent along the Newton direction",
    loops.MAX_ITER: "no convergence in {max_iter} Newton iterations",
}


class StackedStage:
    """Problems idx at basis size K, viscosities B: what the compiled loops take (see
    :mod:`armtraj._solvers.kernels._dense_loops` for the shapes)."""

    def __init__(self, probs: StackedProblems, idx, K: int, B=None, fixed=None):
        self._probs = probs
        self.K, self.idx = int(K), np.asarray(idx)
        self.s, self.w, self.Q, _ = _tables(self.K)
        self.M = len(self.s)
        Tn, c, tw = fixed if fixed is not None else _fixed_part(probs, self.K)
        self.T = probs.T[self.idx]
        self.Tn, self.c, self.tw = Tn[self.idx], c[self.idx], tw[self.idx]
        self.P = _param_rows(probs, self.idx, B)

    def sub(self, keep) -> StackedStage:
        """The same stage restricted to the rows ``keep`` (positions within idx)."""
        keep = np.asarray(keep)
        if keep.dtype != bool and len(keep) == len(self.idx) and np.array_equal(keep, np.arange(len(keep))):
            return self
        new = object.__new__(StackedStage)
        new.__dict__.update(self.__dict__)
        new.idx, new.T, new.Tn, new.c, new.tw, new.P = (
            self.idx[keep],
            self.T[keep],
            self.Tn[keep],
            self.c[keep],
            self.tw[keep],
            self.P[keep],
        )
        return new

    def spd_solve(self, H, g):
        """Steps -H⁻¹g (b, N) and the mask of the rows where H is positive definite (diagonally scaled Cholesky)."""
        H = np.ascontiguousarray(H, dtype=float)
        g = np.ascontiguousarray(g, dtype=float)
        step = np.empty_like(g)
        ok = np.empty(len(g), bool)
        loops.spd_solve_rows(H, g, step, ok)
        return step, ok

    def cost(self, U):
        """Quadrature cost (b,) at U (b, 2, K+1)."""
        U = np.ascontiguousarray(U, dtype=float)
        cost = np.empty(len(U))
        loops.cost_rows(self.P, self.c, self.Tn, self.tw, self.Q, U, cost)
        return cost

    def newton(self, U, tol: float, max_iter: int, final_step: bool = True):
        """:func:`armtraj._solvers.core.newton` on every row in one compiled call (the same results):
        :func:`armtraj._solvers.kernels._dense_loops.certify_rows` with a plan that only converges."""
        b = len(U)
        plan = _plan(tol=tol, max_iter=max_iter, final_step=final_step, certify=True, converge_only=True, sizes=1)
        P = self.P.copy()
        ints, _, Uout, _, hist, off = loops.certify_rows(
            P,
            _knots(self._probs, self.idx),
            self.T,
            self.Tn,
            U,
            np.zeros((b, 2)),
            level_tables((self.K,), False),
            plan,
            np.zeros(6),
            self.K,
        )
        msg = [_NEWTON_MESSAGES[k].format(max_iter=max_iter) for k in ints[:, 5]]
        return (
            Uout,
            ints[:, 3].copy(),
            ints[:, 0] == loops.END_CONVERGED,
            msg,
            [hist[off[j] : off[j + 1]].tolist() for j in range(b)],
        )

    def derivatives(self, U, hessian=True, gauss_newton=False):
        """cost (b,), gradient (b, N) and Hessian (b, N, N) (exact, or Gauss–Newton), N = 2(K+1)."""
        U = np.ascontiguousarray(U, dtype=float)
        b, N = len(U), 2 * (self.K + 1)
        cost, grad = np.empty(b), np.empty((b, N))
        H = np.empty((b, N, N)) if hessian else np.empty((b, 0, 0))
        mode = loops.GRADIENT if not hessian else loops.GAUSS_NEWTON if gauss_newton else loops.EXACT
        loops.derivative_rows(self.P, self.c, self.Tn, self.tw, self.Q, U, mode, cost, grad, H)
        return cost, grad, (H if hessian else None)


@lru_cache(maxsize=64)
def _arm_constants(arm, plane: str):
    """The arm's and the plane's constants as the compiled code takes them, read-only: the row of
    :func:`generated_params` with B = 0 (13,) and :func:`torque_constants` (6,). Made once per arm
    and plane (a solve would otherwise convert the same floats again)."""
    row = np.array(generated_params(arm, plane, np.zeros((2, 2))), dtype=float)
    consts = torque_constants(arm, plane)
    row.setflags(write=False)
    consts.setflags(write=False)
    return row, consts


def _param_rows(probs: StackedProblems, idx, B=None) -> np.ndarray:
    """(b, 13) parameters of the generated code for movements idx: the arm's, viscosities ``B``
    (b, 2, 2) (default the movements' own) and gravity, in the order of :func:`generated_params`."""
    B = probs.B[idx] if B is None else np.asarray(B, dtype=float)
    P = np.empty((len(idx), 13))
    P[:] = _arm_constants(probs.arm, probs.plane)[0]
    P[:, 8:12] = B.reshape(len(idx), 4)
    return P


def _fixed_part(probs: StackedProblems, K: int):
    """Tn (n, 4), c (n, 4, 2, M), tw (n, M) of every movement at basis size K (see :class:`StackedStage`)."""
    s, w, _, Hb = _tables(K)
    hw = _hermite_weights(probs, np.arange(len(probs)))
    Tn = _inverse_powers(probs.T)
    # summed over the six Hermite functions in order, as the compiled certificate does
    c = Hb[None, :, None, :, 0] * hw[:, None, 0, :, None]
    for j in range(1, 6):
        c = c + Hb[None, :, None, :, j] * hw[:, None, j, :, None]
    return Tn, np.ascontiguousarray(c * Tn[:, :, None, None]), probs.T[:, None] * w


def _inverse_powers(T) -> np.ndarray:
    """T^-n, n = 0..3: (n, 4)."""
    return T[:, None] ** _MINUS_N


_MINUS_N = -np.arange(4.0)
_MINUS_N.setflags(write=False)


def _plan(**given) -> np.ndarray:
    """The ``plan`` array of :func:`armtraj._solvers.kernels._dense_loops.certify_rows` (unnamed entries 0)."""
    plan = [0.0] * len(loops.PLAN)
    for k, v in given.items():
        plan[_PLAN_INDEX[k]] = v
    return np.array(plan, dtype=float)


_PLAN_INDEX = {k: j for j, k in enumerate(loops.PLAN)}

#: The sizes whose tables the compiled certificate gets at first (the default levels up to K = 32).
_FIRST_SIZES = 5


#: How a row of the compiled certificate ended, by its END_* code.
_ENDED = {
    loops.END_NEWTON: "newton",
    loops.END_VISCOSITY: "viscosity",
    loops.END_NOT_CERTIFIED: "not-certified",
    loops.END_CERTIFIED: "certified",
    loops.END_AT_LARGEST: "at-largest",
    loops.END_CONVERGED: "converged",
}


def stacked_mean_abs_torque(probs: StackedProblems, idx, U) -> np.ndarray:
    """Mean |τᵢ| (N·m, B = 0) of movements idx with coefficients U (b, 2, K+1): (b, 2).

    The same panels, nodes and exact treatment of sign changes as
    :func:`armtraj._model.viscosity.mean_abs_torque`, for all movements at once in one compiled
    call (:func:`armtraj._solvers.kernels._dense_loops.mean_abs_torque_rows`).
    """
    idx = np.asarray(idx)
    U = np.ascontiguousarray(U, dtype=float)
    Hp, Qp, half = _panel_tables(U.shape[-1] - 1)
    out = np.empty((len(idx), 2))
    loops.mean_abs_torque_rows(
        Hp, Qp, _hermite_weights(probs, idx), probs.T[idx], U, torque_constants(probs.arm, probs.plane), half, out
    )
    return out


class StackedKernel:
    """Point-to-point problems solved together, for :func:`armtraj._solvers.core.certify_cost`.

    ``start``: optional Jacobi coefficients (n, 2, K0+1) to warm-start from
    (default zero: the minimum angle-jerk trajectories).
    """

    n_seg = 1

    def __init__(self, probs: StackedProblems, start=None):
        self.probs = probs
        self.n = len(probs)
        self.B = np.asarray(probs.B, float)
        self.start = start
        self._fixed: dict = {}  # K -> the B-independent part of every movement's stage
        self._states: np.ndarray | None = None  # (n, 2, 3, 2) the end states, for solution()
        self._durations: list = []

    def initial(self, K: int, need_torque: bool = True):
        """(U (n, 2, K+1), mean |τ| (n, 2) of the start trajectories, or None)."""
        if self.start is None:
            U = np.zeros((self.n, 2, K + 1))
            U_start = U
        else:
            U_start = np.asarray(self.start, float)
            U = self.pad(U_start, U_start.shape[-1] - 1, K)
        G = stacked_mean_abs_torque(self.probs, np.arange(self.n), U_start) if need_torque else None
        return U, G

    def certify(
        self,
        sizes,
        U0,
        tau,
        B,
        *,
        tol,
        max_iter,
        gomi,
        certify,
        enrich,
        cost_tol,
        tol_gomi,
        viscosity_tol,
        viscosity_max_iter,
    ) -> dict:
        """The cost certificate of every movement in one compiled call (:func:`armtraj._solvers.core.certify_cost`
        with this kernel; its Python loop is the reference).

        From U0 (n, 2, sizes[0] + 1), the mean torques ``tau`` (n, 2) and the viscosities B
        (n, 2, 2) to start from, through the basis sizes ``sizes``. Returns a dict of arrays per
        movement: ``ended`` (how: "newton", "viscosity", "not-certified", "certified",
        "at-largest"), ``level`` (of the certificate's loop), ``K`` (of the solution), ``U`` (n, 2,
        max(sizes) + 1; a movement's first K + 1 columns), ``cost``, ``change``, ``iterations``,
        ``updates``, ``v_change``, ``B`` and ``solved_B`` (n, 2, 2), ``messages`` (Newton's, of the
        rows it ended; "" for the others), ``histories``, and of the minimum check ``check_cost``,
        ``positive_definite``, ``bound`` (NaN where not checked).
        """
        n = self.n
        sizes = tuple(map(int, sizes))
        P0 = _param_rows(self.probs, np.arange(n), B)
        plan = _plan(
            tol=tol,
            max_iter=max_iter,
            final_step=True,
            gomi=gomi,
            certify=certify,
            enrich=enrich,
            cost_tol=cost_tol,
            tol_gomi=tol_gomi,
            viscosity_tol=viscosity_tol,
            viscosity_max_iter=viscosity_max_iter,
            sizes=len(sizes),
        )
        tau0 = np.array(tau, dtype=float, order="C")
        p = self.probs
        knots, T, Tn, arm_c = (
            _knots(p, slice(None)),
            np.array(p.T, float),
            _inverse_powers(p.T),
            _arm_constants(p.arm, p.plane)[1],
        )
        # the tables of the first sizes first: the larger ones take longer to build than most solves
        # need, so only the rows that reach them are run again, from the start, with all of them
        P, tau = P0.copy(), tau0.copy()
        ints, floats, U, solved, hist, off = loops.certify_rows(
            P, knots, T, Tn, U0, tau, level_tables(sizes[:_FIRST_SIZES], bool(gomi)), plan, arm_c, max(sizes)
        )
        # the end states for solution(): read, not written, by the compiled certificate
        self._states = knots.reshape(n, 2, 3, 2)
        histories = [hist[off[j] : off[j + 1]].tolist() for j in range(n)]
        ended = ints[:, 0].tolist()
        if loops.END_MORE_SIZES in ended:
            more = np.array([j for j, e in enumerate(ended) if e == loops.END_MORE_SIZES])
            P2, tau2 = P0[more], tau0[more]
            i2, f2, U2, s2, h2, o2 = loops.certify_rows(
                P2,
                knots[more],
                T[more],
                Tn[more],
                np.asarray(U0)[more],
                tau2,
                level_tables(sizes, bool(gomi)),
                plan,
                arm_c,
                max(sizes),
            )
            ints[more], floats[more], U[more], solved[more], P[more], tau[more] = i2, f2, U2, s2, P2, tau2
            for j, r in enumerate(more.tolist()):
                histories[r] = h2[o2[j] : o2[j + 1]].tolist()
                ended[r] = int(i2[j, 0])
        return dict(
            ended=[_ENDED[k] for k in ended],
            level=ints[:, 1],
            K=np.array(sizes)[ints[:, 2]],
            U=U,
            cost=floats[:, 0],
            change=floats[:, 1],
            iterations=ints[:, 3],
            updates=ints[:, 4],
            v_change=floats[:, 2],
            B=P[:, 8:12].reshape(n, 2, 2),
            solved_B=solved.reshape(n, 2, 2),
            # Newton's message, of the rows it ended only (the others have their own)
            messages=[
                _NEWTON_MESSAGES[k].format(max_iter=max_iter) if e == loops.END_NEWTON else ""
                for e, k in zip(ended, ints[:, 5].tolist())
            ],
            histories=histories,
            check_cost=floats[:, 3],
            positive_definite=floats[:, 4] == 1.0,
            bound=floats[:, 5],
        )

    def stage(self, idx, K: int, B) -> StackedStage:
        if K not in self._fixed:
            self._fixed[K] = _fixed_part(self.probs, K)
        return StackedStage(self.probs, idx, K, B, self._fixed[K])

    def pad(self, U, K: int, K2: int) -> np.ndarray:
        U2 = np.zeros(U.shape[:-1] + (K2 + 1,))
        m = min(K, K2) + 1
        U2[..., :m] = U[..., :m]
        return U2

    def mean_abs_torque(self, idx, U, K: int) -> np.ndarray:
        return stacked_mean_abs_torque(self.probs, idx, U)

    def unknowns(self, idx, outcomes, K: int) -> np.ndarray:
        """U (b, 2, K+1) of finished rows."""
        return np.stack([o.coeffs.T for o in outcomes])

    def feasible(self, idx, K: int) -> np.ndarray:
        """U of the minimum angle-jerk trajectories between the same end states: no Jacobi terms."""
        return np.zeros((len(idx), 2, K + 1))

    def solution(self, row: int, U, K: int, B, solved_B=None):
        """(None, coefficients (K+1, 2), trajectory) of a finished row.

        The trajectory is made from the kernel's own arrays (:meth:`SpectralTrajectory.of_solver`):
        the end states of every movement are gathered once (by :meth:`certify`, or at the first row
        asked for), and each trajectory gets its own copies of its row and of U."""
        if self._states is None:
            self._states = _knots(self.probs, slice(None)).reshape(self.n, 2, 3, 2)
        if not self._durations:
            self._durations = self.probs.T.tolist()
        coeffs = np.array(U, float).T.copy()
        p = self.probs
        traj = SpectralTrajectory.of_solver(
            p.arm, p.plane, self._durations[row], self._states[row].copy(), coeffs, np.asarray(B, float)
        )
        return None, coeffs, traj
