r"""The one solver core: Newton's method, the Gomi–Osu fixed point and the certificates.

Every torque-change solve runs through this module, whatever its entry point
(:func:`armtraj.solve`, :func:`armtraj.solve_many`, :func:`armtraj.solve_via`,
the extraction search): what differs is only the *kernel* it runs on, chosen
by the problem, not by flags.

Kernels (:mod:`armtraj._solvers.kernels`) give the same small batched
interface on solution arrays ``U`` of shape (b, ...) for b problems at one
basis size K (a *stage*):

``stage.cost(U)`` → (b,)
    The quadrature cost.
``stage.derivatives(U, hessian=True, gauss_newton=False)`` → cost (b,), gradient (b, N), Hessian (b, N, N)
    Exact, or the Gauss–Newton matrix :math:`\sum_m w_m \nabla\dot\tau\nabla\dot\tau^\top`.
``stage.spd_solve(H, g)`` → steps (b, N), mask of the rows where H is positive definite
    Dense batched Cholesky (stacked kernel) or banded Cholesky (piecewise kernel).
``stage.sub(keep)``
    The same stage restricted to some rows.

and, optionally, its own compiled or leaner forms of the core's steps, which the core then
calls instead (the core's own forms stay their references, tested bit for bit):
``stage.newton(U, tol, max_iter, final_step)`` (:func:`newton`; both kernels),
``stage.newton_step(U)`` (:func:`newton_step`) and ``stage.positive_definite(U)`` (the
definiteness of :func:`minimum_check`; the piecewise kernel, whose Hessian is banded).

and, per problem set (a *kernel*): ``stage(idx, K, B)``, ``initial(K)``,
``pad(U, K, K2)``, ``mean_abs_torque(idx, U, K)`` and ``solution(row, U, K,
B)``. The stacked kernel holds many point-to-point movements; the piecewise
kernel one movement through via points (or a point-to-point movement with
the residual certificate's quadrature).

Two certificates:

``"cost"`` (:func:`certify_cost`)
    Level by level through the basis sizes: the Galerkin optimum at K (with
    the Gomi–Osu rule, at its viscosity fixed point), then one Newton step
    in the basis K' > K from the solution padded with zeros. Its predicted
    decrease :math:`\delta = -\tfrac12 g^\top p` and the decrease it
    achieves bound how much the cost can still fall; certified when
    :math:`\max(\delta, C_K - C_{K'}) \le \text{cost\_tol}\cdot C_{K'}`.
``"residual"`` (:func:`certify_residual`)
    The pointwise Euler–Poisson residual of Eq. (21) after a collocation
    polish, raising K until it meets ``ep_tol``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from armtraj._model.viscosity import gomi_osu, mean_abs_torque
from armtraj._solvers.kernels.collocation import ep_residual, newton_collocation, wada2001
from armtraj._solvers.kernels.piecewise import PiecewiseStage, spline_start
from armtraj._solvers.options import SolverOptions
from armtraj._solvers.problem import Layout, Problem, SpectralSolution
from armtraj._solvers.status import Outcome, Status, judge

__all__ = [
    "newton",
    "newton_batched",
    "newton_step",
    "newton_step_dense",
    "anderson",
    "certify_cost",
    "certify_residual",
    "solve_fixed_B",
    "newton_tolerance",
    "minimum_check",
]


def newton_tolerance(opts: SolverOptions) -> float:
    """Relative Newton decrement at which the cost certificate's Newton iteration stops.

    The enrichment step measures what is left of the decrement at K, so
    Newton's method need not go below a hundredth of ``cost_tol``; ``tol``
    can only ask for more.
    """
    return max(opts.tol, 1e-2 * opts.cost_tol)


def newton_step(stage, U):
    """cost (b,), gradient (b, N), Newton step (b, N) and the rows that have none.

    The exact Hessian where it is positive definite and gives a descent
    direction; elsewhere the Gauss–Newton matrix with a ridge of 1e-14 of its
    mean diagonal (positive semi-definite by construction, so the ridge only
    guards against rounding). A stage may take the step itself (``stage.newton_step``:
    the piecewise kernel's, without a dense Hessian); :func:`newton_step_dense` is then its
    reference (tests/test_piecewise_newton.py checks that they agree bit for bit).
    """
    own = getattr(stage, "newton_step", None)
    return own(U) if own is not None else newton_step_dense(stage, U)


def newton_step_dense(stage, U):
    """:func:`newton_step` from the stage's ``derivatives`` and ``spd_solve`` (its dense Hessians)."""
    b = len(U)
    cost, g, H = stage.derivatives(U)
    step, ok = stage.spd_solve(H, g)
    ok &= np.einsum("bi,bi->b", g, step) < 0
    failed = np.zeros(b, bool)
    bad = ~ok
    if bad.any():
        sub = stage.sub(bad)
        _, _, Hgn = sub.derivatives(U[bad], gauss_newton=True)
        N = Hgn.shape[-1]
        ridge = 1e-14 * np.einsum("bii->b", Hgn) / N
        s2, ok2 = sub.spd_solve(Hgn + ridge[:, None, None] * np.eye(N), g[bad])
        step[bad] = s2
        failed[np.nonzero(bad)[0][~ok2]] = True
    return cost, g, step, failed


def newton(stage, U, tol: float, max_iter: int, final_step: bool = True):
    """Batched Newton's method with a backtracking (Armijo) line search on the cost.

    A row stops at the iteration whose Newton decrement :math:`-g^\\top p` is
    at most ``tol`` times its cost. With ``final_step`` that last step is
    taken too, unless it raises the cost beyond rounding (what is left of the
    decrement is then of the order of its square, and a re-solve after a
    small change of the problem, a Gomi–Osu update, moves at all); without
    it the row stops where it is.

    Returns (U, iterations (b,), converged (b,), messages, histories), the
    history of a row being its cost after each iteration.

    A stage may run this algorithm itself, compiled (``stage.newton``: both kernels' stages do,
    in one call for all rows); :func:`newton_batched` is then its reference
    (tests/test_stacked.py and tests/test_piecewise_newton.py check that they agree).
    """
    if hasattr(stage, "newton"):
        return stage.newton(U, tol, max_iter, final_step)
    return newton_batched(stage, U, tol, max_iter, final_step)


def newton_batched(stage, U, tol: float, max_iter: int, final_step: bool = True):
    """:func:`newton` for every stage, as batched array operations over the rows."""
    b = len(U)
    U = U.copy()
    its = np.zeros(b, int)
    done = np.zeros(b, bool)
    msg = [""] * b
    hist: list = [[] for _ in range(b)]
    active = np.arange(b)
    st = stage
    for it in range(1, max_iter + 1):
        if not len(active):
            break
        Ua = U[active].reshape(len(active), -1)
        # the dense step, whatever the stage's own: this loop is the compiled loops' reference
        cost, g, step, failed = newton_step_dense(st, U[active])
        dec = -np.einsum("bi,bi->b", g, step)
        last = (dec <= tol * np.maximum(cost, 1e-300)) & ~failed
        for k in np.nonzero(failed)[0]:
            msg[active[k]] = "singular Gauss-Newton matrix"
            its[active[k]] = it
        if not final_step:
            for k in np.nonzero(last)[0]:
                r = active[k]
                done[r], its[r], msg[r] = True, it - 1, "Newton decrement below tolerance"
                hist[r].append(float(cost[k]))
        rows = np.nonzero(~failed & (~last if not final_step else True))[0]
        lam = np.ones(len(rows))
        base, d0, s0 = cost[rows], dec[rows], step[rows]
        fin_row = last[rows] if final_step else np.zeros(len(rows), bool)
        pending = np.arange(len(rows))
        trial = Ua[rows].copy()
        c_acc = base.copy()
        while len(pending):
            cand = Ua[rows[pending]] + lam[pending, None] * s0[pending]
            c_new = st.sub(rows[pending]).cost(cand.reshape((len(pending),) + U.shape[1:]))
            acc = (c_new <= base[pending] - 1e-4 * lam[pending] * d0[pending]) | (lam[pending] < 1e-10)
            # a final step is taken unless it raises the cost beyond rounding: its decrement is
            # tiny, so the Armijo test is at the mercy of rounding
            acc |= fin_row[pending] & (c_new <= base[pending] * (1 + 1e-13))
            give_up = fin_row[pending] & ~acc
            trial[pending[acc]] = cand[acc]
            c_acc[pending[acc]] = c_new[acc]
            lam[pending[give_up]] = 0.0
            pending = pending[~(acc | give_up)]
            lam[pending] *= 0.5
        stuck = (lam < 1e-10) & ~fin_row
        for k in np.nonzero(stuck)[0]:
            msg[active[rows[k]]] = "line search failed: no descent along the Newton direction"
            its[active[rows[k]]] = it
        moved = ~stuck
        # a final step that does not descend (the decrement is at rounding level) is not taken
        take = moved & ~(fin_row & (lam < 1e-10))
        U[active[rows[take]]] = trial[take].reshape((int(take.sum()),) + U.shape[1:])
        for k in np.nonzero(moved)[0]:
            r = active[rows[k]]
            its[r] = it
            hist[r].append(float(c_acc[k] if take[k] else base[k]))
        fin = rows[moved & fin_row]
        done[active[fin]] = True
        for k in fin:
            msg[active[k]] = "Newton decrement below tolerance"
        keep = rows[moved & ~fin_row]
        active, st = active[keep], st.sub(keep)
    for k in active:
        msg[k] = f"no convergence in {max_iter} Newton iterations"
    return U, its, done, msg, hist


def minimum_check(stage, U, U_feasible) -> list:
    """Why each row's solution is not a minimum of the discretized cost ("" where it is one).

    A certificate of stationarity (the Euler–Poisson residual, or a converged
    Newton iteration) is not one of minimality: the collocation methods can
    stop at saddle points. Two tests, each sufficient to reject: the cost is
    above that of ``U_feasible`` (the minimum angle-jerk trajectory through
    the same points, a feasible point of the same problem), or the Hessian of
    the discretized cost at the solution is not positive definite (its
    Cholesky factorization fails). Passing both, the solution is a strict
    local minimum of the discretized cost below the angle-jerk bound.
    """
    own = getattr(stage, "positive_definite", None)
    if own is not None:
        cost, pd = own(U)  # the piecewise kernel's, without a dense Hessian
    else:
        cost, g, H = stage.derivatives(U)
        _, pd = stage.spd_solve(H, g)
    bound = stage.cost(U_feasible)
    return [_not_a_minimum(cost[j], bool(pd[j]), bound[j]) for j in range(len(U))]


def _not_a_minimum(cost: float, positive_definite: bool, bound: float) -> str:
    """The verdict of :func:`minimum_check` from its three numbers ("" for a minimum)."""
    if not cost <= bound * (1 + 1e-9):
        return (
            f"its cost {cost:.10g} is above {bound:.10g}, the cost of the minimum angle-jerk "
            "trajectory through the same points"
        )
    if not positive_definite:
        return "the Hessian of the discretized cost there is not positive definite"
    return ""


def anderson(G, tau, history: dict, idx, fin) -> np.ndarray:
    r"""The next mean absolute torques of the Gomi–Osu fixed point, Anderson-mixed (depth 1).

    The plain update :math:`\tau \leftarrow G(\tau)` (the mean |τᵢ| of the optimum for
    B(τ)) converges linearly, by a factor of 0.05-0.3 per update. With the residuals
    :math:`r = G(\tau) - \tau` of this and the previous update, the mixed update
    :math:`G_k - \gamma (G_k - G_{k-1})`, :math:`\gamma = \Delta r \cdot r_k / |\Delta r|^2`,
    is the secant step on the residual; it has the same fixed point. Rows that have
    converged (``fin``) or have no history take the plain update; ``history`` (row -> (G, r))
    is updated in place.
    """
    r = G - tau
    new = G.copy()
    for j, row in enumerate(idx):
        if row in history and not fin[j]:
            G0, r0 = history[row]
            dr = r[j] - r0
            den = float(dr @ dr)
            if den > 0:
                cand = G[j] - (float(dr @ r[j]) / den) * (G[j] - G0)
                if np.all(np.isfinite(cand)) and np.all(cand >= 0):
                    new[j] = cand
        history[row] = (G[j], r[j])
    return new


#: The details of the cost certificate's outcomes (the Python loop's and the compiled one's).
_NO_FIXED_POINT = "viscosity fixed point not reached"
_NOT_CERTIFIED = "not certified (certify=False)"


def _enriched(K: int, K2: int, certified: bool) -> str:
    """The detail of an outcome whose enrichment step from K to K2 ended the certificate."""
    if certified:
        return f"cost certified by enriching the basis from K = {K} to {K2}"
    return f"enriching the basis from K = {K} to {K2} at the largest size"


class _Book:
    """The running record of a batch: per row what :class:`Outcome` will hold."""

    def __init__(self, n: int, B: np.ndarray):
        self.B = B  # (n, 2, 2), updated in place by the fixed point
        self.solved_B = B.copy()  # the B of each row's last Newton solve
        self.iterations = np.zeros(n, int)
        self.v_its = np.zeros(n, int)
        self.v_change = np.zeros(n)
        self.v_ok = np.ones(n, bool)
        self.history: list = [[] for _ in range(n)]
        self.final: list = [None] * n


def certify_cost(kernel, opts: SolverOptions, gomi_osu_rule: bool, warm_K: int | None = None, tau=None) -> list:
    """Galerkin optimum of every problem of ``kernel``, certified by basis enrichment.

    ``opts.levels`` gives the basis sizes: Newton's method converges at the
    first (to a decrement of :func:`newton_tolerance` of the cost); then each
    level takes one Newton step in the next larger basis, until that step
    changes the cost by at most ``cost_tol`` (relative). Rows whose step does
    not descend are re-converged by Newton's method at that size. Rows that
    are not certified at the last size keep their last solution (status
    ``cost-not-certified``). A fixed ``basis_size`` K (levels [K, K + 8])
    returns the solution at K and uses the step only for the certificate;
    ``certify=False`` stops after the first level.

    With ``gomi_osu_rule`` (the kernel's B is then only the start), B of every
    row is iterated to its fixed point B ← B(τᵐᵃ) at each size, Anderson-mixed
    (:func:`anderson`), at most ``viscosity_max_iter`` updates per size: the
    enriched solution is brought to its own fixed point and the change of the
    cost this brings counts too, against a tenth of ``cost_tol`` (B follows
    the trajectory to first order, the cost at fixed B only to second).

    ``warm_K``: the basis size of a warm start (the kernel's initial
    solution); the levels then begin one size below it, so that a sequence of
    warm-started solves (re-planning, via-time optimization) does not climb in K.

    ``tau`` (n, 2): the mean absolute torques (N·m) that start the Gomi–Osu
    fixed point, a nearby movement's (an extraction's trials start from the
    movement they change); default those of the kernel's initial solution.

    Returns one :class:`Outcome` per problem, in order.
    """
    n = kernel.n
    sizes = opts.levels(kernel.n_seg)
    fixed = opts.basis_size != "auto"
    if warm_K is not None and not fixed:
        first = next((j for j, k in enumerate(sizes) if k >= warm_K), len(sizes) - 1)
        sizes = sizes[max(0, min(first - 1, len(sizes) - 2)) :]
    enrich = not fixed
    ntol = newton_tolerance(opts)
    U0, G0 = kernel.initial(sizes[0], need_torque=gomi_osu_rule and tau is None)
    B = np.array(kernel.B, dtype=float)
    tau0 = tau
    tau = np.zeros((n, 2))  # Gomi-Osu: the mean |tau_i| B is made of
    if gomi_osu_rule:
        tau[:] = G0 if tau0 is None else tau0
        B[:] = gomi_osu(tau)
    tol_gomi = 0.1 * opts.cost_tol if gomi_osu_rule else opts.cost_tol
    if hasattr(kernel, "certify"):
        out = kernel.certify(
            sizes,
            U0,
            tau,
            B,
            tol=ntol,
            max_iter=opts.max_iter,
            gomi=gomi_osu_rule,
            certify=opts.certify,
            enrich=enrich,
            cost_tol=opts.cost_tol,
            tol_gomi=tol_gomi,
            viscosity_tol=opts.viscosity_tol,
            viscosity_max_iter=opts.viscosity_max_iter,
        )
        return _compiled_outcomes(kernel, opts, sizes, out)
    book = _Book(n, B)

    def record(r, U, K, cost, message, newton_ok=True, change=math.nan):
        status, text = judge(
            opts,
            newton_ok=newton_ok,
            viscosity_ok=bool(book.v_ok[r]),
            detail=message,
            K=K,
            certificate="cost",
            cost_change=change,
            viscosity_iterations=int(book.v_its[r]),
            viscosity_change=float(book.v_change[r]),
        )
        sol, coeffs, traj = kernel.solution(r, U, K, book.B[r].copy(), book.solved_B[r].copy())
        book.final[r] = Outcome(
            status=status,
            message=text,
            K=int(K),
            cost=float(cost),
            iterations=int(book.iterations[r]),
            B=book.B[r].copy(),
            viscosity_iterations=int(book.v_its[r]),
            viscosity_change=float(book.v_change[r]),
            certificate="cost",
            cost_change=float(change),
            history=book.history[r],
            solution=sol,
            coeffs=coeffs,
            trajectory=traj,
        )

    def converge_newton(idx, U, K):
        """Converge rows idx at K; record the failures; return (U, mask of the converged)."""
        stage = kernel.stage(idx, K, book.B[idx])
        book.solved_B[idx] = book.B[idx]
        U, its, ok, msg, hist = newton(stage, U, ntol, opts.max_iter)
        book.iterations[idx] += its
        for j, r in enumerate(idx):
            book.history[r] += hist[j]
        for j in np.nonzero(~ok)[0]:
            record(idx[j], U[j], K, stage.sub([j]).cost(U[j : j + 1])[0], msg[j], newton_ok=False)
        return U, ok

    def converge(idx, U, K):
        """Newton at K and, with the Gomi–Osu rule, B updates to the fixed point: (idx, U) that made it."""
        if not gomi_osu_rule:
            U, ok = converge_newton(idx, U, K)
            return idx[ok], U[ok]
        done_idx, done_U = [idx[:0]], [U[:0]]
        updates = np.zeros(n, int)  # viscosity_max_iter bounds one fixed point
        history: dict = {}
        while len(idx):
            U, ok = converge_newton(idx, U, K)
            idx, U = idx[ok], U[ok]
            if not len(idx):
                break
            G = kernel.mean_abs_torque(idx, U, K)
            change = np.max(np.abs(gomi_osu(G) - book.B[idx]), axis=(1, 2))
            book.v_change[idx] = change
            fin = change <= opts.viscosity_tol
            tau[idx] = anderson(G, tau[idx], history, idx, fin)
            book.B[idx] = gomi_osu(tau[idx])
            done_idx.append(idx[fin])
            done_U.append(U[fin])
            book.v_its[idx[~fin]] += 1
            updates[idx[~fin]] += 1
            over = ~fin & (updates[idx] >= opts.viscosity_max_iter)
            for j in np.nonzero(over)[0]:
                book.v_ok[idx[j]] = False
                record(
                    idx[j],
                    U[j],
                    K,
                    kernel.stage(idx[j : j + 1], K, book.B[idx[j : j + 1]]).cost(U[j : j + 1])[0],
                    _NO_FIXED_POINT,
                )
            keep = ~fin & ~over
            idx, U = idx[keep], U[keep]
        return np.concatenate(done_idx), np.concatenate(done_U)

    with np.errstate(over="ignore", invalid="ignore"):
        idx, U = converge(np.arange(n), U0, sizes[0])
        if not opts.certify:
            for j, r in enumerate(idx):
                record(
                    r,
                    U[j],
                    sizes[0],
                    kernel.stage(idx[j : j + 1], sizes[0], book.B[idx[j : j + 1]]).cost(U[j : j + 1])[0],
                    _NOT_CERTIFIED,
                )
            return book.final
        for level in range(len(sizes) - 1):
            if not len(idx):
                break
            K, K2 = sizes[level], sizes[level + 1]
            if gomi_osu_rule and level > 0:
                idx, U = converge(idx, U, K)
                if not len(idx):
                    break
            stage2 = kernel.stage(idx, K2, book.B[idx])
            U2 = kernel.pad(U, K, K2)
            c0, g, step, failed = newton_step(stage2, U2)
            Un = U2 + step.reshape(U2.shape)
            c1 = stage2.cost(Un)
            book.iterations[idx] += 1
            predicted = -0.5 * np.einsum("bi,bi->b", g, step)
            change = np.maximum(predicted, c0 - c1) / np.maximum(c1, 1e-300)
            # a step that changes the cost only at rounding level counts as descending
            good = ~failed & (c1 <= c0 * (1 + 1e-13)) & np.isfinite(c1)
            last = level == len(sizes) - 2
            cert = good & (change <= opts.cost_tol)
            message, at_largest = _enriched(K, K2, True), _enriched(K, K2, False)
            ends = cert | last
            carry_idx, carry_U = idx[:0], U2[:0]
            if not enrich or not gomi_osu_rule:
                for j in np.nonzero(ends)[0]:
                    if enrich and good[j]:
                        record(idx[j], Un[j], K2, c1[j], message if cert[j] else at_largest, change=change[j])
                    else:
                        record(
                            idx[j],
                            U[j],
                            K,
                            c0[j],
                            message if cert[j] else at_largest,
                            change=change[j] if good[j] else math.nan,
                        )
            else:
                # B moves with K: bring the enriched solutions to their own fixed point; the
                # cost change counts that move too
                for j in np.nonzero(ends & ~good)[0]:
                    record(idx[j], U[j], K, c0[j], at_largest)
                cand = ends & good
                c_K = dict(zip(idx[cand], c0[cand]))
                ch = dict(zip(idx[cand], change[cand]))
                f_idx, f_U = converge(idx[cand], Un[cand], K2)
                f_cost = kernel.stage(f_idx, K2, book.B[f_idx]).cost(f_U) if len(f_idx) else np.zeros(0)
                total = np.array([max(ch[r], abs(c - c_K[r]) / max(c, 1e-300)) for r, c in zip(f_idx, f_cost)])
                ok = (total <= tol_gomi) | last
                for j in np.nonzero(ok)[0]:
                    record(
                        f_idx[j],
                        f_U[j],
                        K2,
                        f_cost[j],
                        message if total[j] <= opts.cost_tol else at_largest,
                        change=total[j],
                    )
                carry_idx, carry_U = f_idx[~ok], f_U[~ok]
            rest = ~ends
            nxt_idx, nxt_U = idx[rest], np.where(_rows(good[rest], U2), Un[rest], U2[rest])
            if gomi_osu_rule:
                idx = np.concatenate([nxt_idx, carry_idx])
                U = np.concatenate([nxt_U, carry_U])  # the next level re-converges them (with B) at K2
                continue
            idx, U = nxt_idx, nxt_U
            redo = ~good[rest]
            if redo.any():
                Ur, ok = converge_newton(idx[redo], U[redo], K2)
                U[redo] = Ur
                keep = np.ones(len(idx), bool)
                keep[np.nonzero(redo)[0][~ok]] = False
                idx, U = idx[keep], U[keep]
        _check_minima(kernel, book, opts)
    return book.final


def _compiled_outcomes(kernel, opts: SolverOptions, sizes, out: dict) -> list:
    """The :class:`Outcome` of every row of a kernel's compiled certificate (``kernel.certify``):
    the statuses, messages and minimum checks that :func:`certify_cost`'s loop records."""
    final = []
    # the per-row numbers as Python ints and floats, each array converted once (the same values
    # element by element, for a batch of thousands of rows)
    levels, Ks, changes, updates, v_changes, costs, iterations, check_costs, positive, bounds = (
        out[k].tolist()
        for k in (
            "level",
            "K",
            "change",
            "updates",
            "v_change",
            "cost",
            "iterations",
            "check_cost",
            "positive_definite",
            "bound",
        )
    )
    for r, how in enumerate(out["ended"]):
        lev, K, change = levels[r], Ks[r], changes[r]
        if how == "newton":
            detail = out["messages"][r]
        elif how == "viscosity":
            detail = _NO_FIXED_POINT
        elif how == "not-certified":
            detail = _NOT_CERTIFIED
        else:
            detail = _enriched(sizes[lev], sizes[lev + 1], how == "certified")
        v_its, v_change = updates[r], v_changes[r]
        status, text = judge(
            opts,
            newton_ok=how != "newton",
            viscosity_ok=how != "viscosity",
            detail=detail,
            K=K,
            certificate="cost",
            cost_change=change,
            viscosity_iterations=v_its,
            viscosity_change=v_change,
        )
        if status is Status.CONVERGED:
            why = _not_a_minimum(check_costs[r], positive[r], bounds[r])
            if why:
                status, text = judge(
                    opts,
                    newton_ok=True,
                    viscosity_ok=True,
                    detail=text,
                    K=K,
                    certificate="cost",
                    cost_change=change,
                    minimum=why,
                )
        B = out["B"][r].copy()
        sol, coeffs, traj = kernel.solution(r, out["U"][r, :, : K + 1], K, B, out["solved_B"][r].copy())
        final.append(
            Outcome(
                status=status,
                message=text,
                K=K,
                cost=costs[r],
                iterations=iterations[r],
                B=B,
                viscosity_iterations=v_its,
                viscosity_change=v_change,
                certificate="cost",
                cost_change=change,
                history=out["histories"][r],
                solution=sol,
                coeffs=coeffs,
                trajectory=traj,
            )
        )
    return final


def _check_minima(kernel, book, opts) -> None:
    """Re-judge the converged rows of ``book`` with :func:`minimum_check`, batched by basis size."""
    rows = [r for r, o in enumerate(book.final) if o is not None and o.status is Status.CONVERGED]
    for K in sorted({book.final[r].K for r in rows}):
        idx = np.array([r for r in rows if book.final[r].K == K])
        U = kernel.unknowns(idx, [book.final[r] for r in idx], K)
        why = minimum_check(kernel.stage(idx, K, np.stack([book.final[r].B for r in idx])), U, kernel.feasible(idx, K))
        for r, w in zip(idx, why):
            if w:
                o = book.final[r]
                status, text = judge(
                    opts,
                    newton_ok=True,
                    viscosity_ok=True,
                    detail=o.message,
                    K=K,
                    certificate="cost",
                    cost_change=o.cost_change,
                    minimum=w,
                )
                book.final[r] = dataclasses.replace(o, status=status, message=text)


def _rows(mask, U):
    """``mask`` (b,) shaped to broadcast over the rows of U."""
    return mask.reshape((-1,) + (1,) * (U.ndim - 1))


# ----------------------------------------------------------------------------------------
# the residual certificate


def solve_fixed_B(
    prob: Problem,
    K: int,
    method: str = "galerkin",
    start=None,
    tol: float = 1e-12,
    max_iter: int = 200,
    collocation_points: int | None = None,
    polish: bool = True,
    lean: bool = False,
) -> SpectralSolution:
    """Run one method at one basis size K on a constant-B problem.

    ``start`` warm-starts: a :class:`SpectralSolution` of the same knots (any
    K; coefficients are truncated or zero-padded), or an unknown vector u of
    this K, or None (the quintic Hermite base alone: for a point-to-point
    movement the minimum angle-jerk trajectory). For ``galerkin`` with
    ``polish`` the Galerkin optimum is followed by a few collocation Newton
    steps, so that the Euler–Poisson equations hold pointwise (the Galerkin
    residual is weakest at the segment ends, where every basis function
    vanishes to third order). ``lean``: the cost certificate's quadrature
    (see :class:`Layout`).
    """
    layout = Layout(prob, K, lean)
    if isinstance(start, SpectralSolution):
        u = layout.repack(start.layout, start.u)
    elif start is None:
        u = np.zeros(layout.N)
    else:
        u = np.asarray(start, dtype=float).copy()
    if method in ("wada2001", "newton") and prob.n_seg != 1:
        raise ValueError(f"method {method!r} solves point-to-point problems only")
    # A diverging iterate overflows on its way out; that is detected (non-finite
    # coefficients or residuals end the iteration) and reported, not printed.
    with np.errstate(over="ignore", invalid="ignore"):
        M = collocation_points if collocation_points is not None else 4 * (K + 1)
        if method == "galerkin":
            U, its, ok, msg, hist = newton(PiecewiseStage(layout), u[None], tol, max_iter, final_step=lean)
            g = SpectralSolution(U[0], layout, int(its[0]), bool(ok[0]), msg[0], hist[0])
            if not (g.converged and polish):
                return g
            p = newton_collocation(layout, g.u, 1e-10, 10, M)
            if not p.converged:
                # Keep the Galerkin optimum (its cost is right); the certificate then tells.
                return SpectralSolution(
                    g.u,
                    layout,
                    g.iterations + p.iterations,
                    True,
                    f"{g.message}; collocation polish failed ({p.message}), Galerkin solution kept",
                    g.history + p.history,
                )
            return SpectralSolution(
                p.u,
                layout,
                g.iterations + p.iterations,
                True,
                f"{g.message}; collocation polish: {p.message}",
                g.history + p.history,
            )
        if method == "wada2001":
            return wada2001(layout, u, tol, max_iter, M)
        if method == "newton":
            return newton_collocation(layout, u, tol, max_iter, M)
    raise ValueError(f"unknown method {method!r}")


def _tail(layout: Layout, u) -> float:
    """Size of the last three coefficients of every segment relative to the largest (resolution)."""
    coeffs = layout.unpack(u)[0]
    big = np.max(np.abs(coeffs))
    return float(np.max(np.abs(coeffs[:, -3:])) / big) if big > 0 else 0.0


def initial_solution(prob: Problem, gomi_osu_rule: bool, start):
    """(start, B) of a solve: through via points the angle-jerk spline if no start is given; with
    the Gomi–Osu rule, B of the start (or of the minimum angle-jerk trajectory)."""
    if start is None and prob.n_seg > 1:
        start = spline_start(prob)
    B = np.asarray(prob.B, dtype=float)
    if gomi_osu_rule:
        base = (
            start if start is not None else SpectralSolution(np.zeros(Layout(prob, 0).N), Layout(prob, 0), 0, True, "")
        )
        B = gomi_osu(mean_abs_torque(base.layout.trajectory(base.u)))
    return start, B


def certify_residual(prob: Problem, gomi_osu_rule: bool, opts: SolverOptions, start=None) -> Outcome:
    r"""Minimum (commanded) torque change through the knots of ``prob``, certified by the residual.

    Three phases:

    1. choose K: the smallest of ``opts.auto_sizes`` (``auto_sizes_via``
       through via points) whose solution is resolved (galerkin: the last
       coefficients are below 1e-12 of the largest; collocation methods: the
       certificate meets ``ep_tol``), or the given ``basis_size``;
    2. with the Gomi–Osu rule, iterate B ← B(τ^{ma}(θ)) to a fixed point,
       re-solving warm-started at that K (``prob.B`` is ignored then);
    3. certify: polish (galerkin), evaluate the Euler–Poisson residual on
       every segment, and raise K while it exceeds ``ep_tol``; with the
       Gomi–Osu rule, check that B is still a fixed point for the certified
       trajectory (else return to phase 2).

    ``start``, a :class:`SpectralSolution` of the same knots, warm-starts
    every phase (and, with ``basis_size="auto"``, the search starts at its K).
    """
    # a diverging collocation iterate overflows on its way out; that is detected and reported, not printed
    with np.errstate(over="ignore", invalid="ignore"):
        return _certify_residual(prob, gomi_osu_rule, opts, start)


def _certify_residual(prob: Problem, gomi_osu_rule: bool, opts: SolverOptions, start) -> Outcome:
    auto = opts.basis_size == "auto"
    sizes = list(opts.auto_sizes if prob.n_seg == 1 else opts.auto_sizes_via) if auto else [int(opts.basis_size)]
    if start is not None and auto:
        sizes = [k for k in sizes if k >= start.K] or sizes[-1:]
    start, B = initial_solution(prob, gomi_osu_rule, start)
    galerkin = opts.method == "galerkin"
    its, hist = 0, []
    v_it, v_change = 0, 0.0

    def run(K, sol0, B, polish):
        nonlocal its, hist
        sol = solve_fixed_B(
            prob.replace(B=np.asarray(B, float)),
            K,
            opts.method,
            sol0,
            opts.tol,
            opts.max_iter,
            opts.collocation_points,
            polish,
        )
        its += sol.iterations
        hist += sol.history
        return sol

    def done(sol, ok, message, v_ok, cert=None):
        emax, erel, per = cert if cert is not None else ep_residual(sol.layout, sol.u)
        why = ""
        if ok and v_ok and erel <= opts.ep_tol:
            layout = Layout(prob.replace(B=np.asarray(B, float)), sol.K)
            feasible = layout.repack(start.layout, start.u) if start is not None else np.zeros(layout.N)
            why = minimum_check(PiecewiseStage(layout), sol.u[None], feasible[None])[0]
        status, text = judge(
            opts,
            newton_ok=ok,
            viscosity_ok=v_ok,
            detail=message,
            K=sol.K,
            certificate="residual",
            ep_max=emax,
            ep_rel=erel,
            viscosity_iterations=v_it,
            viscosity_change=v_change,
            minimum=why,
        )
        return Outcome(
            status=status,
            message=text,
            K=sol.K,
            cost=math.nan,
            iterations=its,
            B=np.asarray(B, float),
            viscosity_iterations=v_it,
            viscosity_change=v_change,
            certificate="residual",
            ep_max=emax,
            ep_rel=erel,
            ep_segments=per,
            history=hist,
            solution=sol,
            trajectory=sol.layout.trajectory(sol.u, np.asarray(B, float)),
        )

    # phase 1: basis size
    sol, ki = start, 0
    for ki, K in enumerate(sizes):
        trial = run(K, sol, B, polish=False)
        if not trial.converged:
            if ki + 1 < len(sizes) and not galerkin:
                continue
            return done(trial, False, trial.message, False)
        sol = trial
        if galerkin and _tail(sol.layout, sol.u) <= 1e-12:
            break
        if not galerkin and ep_residual(sol.layout, sol.u)[1] <= opts.ep_tol:
            break
    K = sizes[ki]
    while True:
        # phase 2: viscosity fixed point
        while gomi_osu_rule:
            B_new = gomi_osu(mean_abs_torque(sol.layout.trajectory(sol.u)))
            v_change = float(np.max(np.abs(B_new - B)))
            B = B_new
            if v_change <= opts.viscosity_tol:
                break
            v_it += 1
            if v_it >= opts.viscosity_max_iter:
                return done(sol, True, _NO_FIXED_POINT, False)
            trial = run(K, sol, B, polish=False)
            if not trial.converged:
                return done(trial, False, trial.message, False)
            sol = trial
        if not opts.certify:
            return done(sol, True, _NOT_CERTIFIED, True, (math.nan, math.nan, []))
        # phase 3: certificate
        while True:
            trial = run(K, sol, B, polish=True)
            if not trial.converged:
                return done(trial, False, trial.message, False)
            sol = trial
            cert = ep_residual(sol.layout, sol.u)
            erel = cert[1]
            if erel <= opts.ep_tol or not auto or ki + 1 >= len(sizes):
                break
            ki += 1
            K = sizes[ki]
        if erel > opts.ep_tol:
            # No larger K is allowed (a fixed basis_size, or the last auto size): the basis is what fails.
            # Iterating B further cannot help and would end as a misleading viscosity-not-converged.
            return done(sol, True, sol.message, True, cert)
        if gomi_osu_rule:
            B_chk = gomi_osu(mean_abs_torque(sol.layout.trajectory(sol.u)))
            v_change = float(np.max(np.abs(B_chk - B)))
            if v_change > opts.viscosity_tol and v_it < opts.viscosity_max_iter:
                v_it += 1
                continue
        return done(sol, True, sol.message, v_change <= opts.viscosity_tol, cert)
