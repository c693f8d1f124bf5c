r"""The Newton-like method: Newton iteration on the Euler–Poisson boundary-value problem.

Wada et al. (2001) compare their spectral method with "the Newton-like
method (Uno et al. 1989)", an algorithm "to guarantee the local optimality of
the converged trajectory mathematically" that "often becomes unstable
according to the parameter value of the dynamics such as the viscosity, and
then, often diverges", and "occasionally diverges according to the positions
of the starting and final points". The paper gives no further detail. This
module is a reconstruction: a standard, correct Newton method on the same
two-point boundary-value problem.

The Euler–Poisson equations (Eq. 11) are affine in the highest derivatives,
:math:`E = A_4\theta^{(4)} + A_5\theta^{(5)} + A_6\theta^{(6)} + R` (the
generated ``ep_affine``; :math:`A_n` and R depend on θ..θ'''), so

.. math::
    \theta^{(6)} = -A_6^{-1}\,(A_4\theta^{(4)} + A_5\theta^{(5)} + R),

a 12-state first-order system :math:`y = (\theta, \theta', \dots, \theta^{(5)})`
with the six boundary conditions θ, θ', θ'' at each end (rest to rest). It is
solved in normalized time s = t/T (state :math:`y_n = T^n\theta^{(n)}`) by
:func:`scipy.integrate.solve_bvp`: 4th-order Lobatto IIIA collocation, damped
Newton on the collocation equations with the exact Jacobian (from the
generated ``ep_jac``: :math:`\partial\theta^{(6)}/\partial\theta^{(n)} =
-A_6^{-1}\,\partial E/\partial\theta^{(n)}`), mesh refinement until the
relative collocation residuals are below ``tol``. The start is the minimum
angle-jerk quintic (Eq. 5) on a uniform mesh of ``nodes`` points.

Nothing is tuned to make it succeed: no continuation in the viscosity, no
restarts. It is reported converged only if solve_bvp reports success
(status 0) *and* the largest relative collocation residual is at most
``tol`` *and* the boundary conditions hold to ``bc_tol``; otherwise the
result carries solve_bvp's status and message, e.g. when the mesh grows past
``max_nodes`` (Newton diverging as the mesh is refined) or the Jacobian is
singular.

The returned trajectory is solve_bvp's C¹ cubic interpolant of the 12
states: θ..θ⁽⁵⁾ from the interpolant and θ⁽⁶⁾ from its derivative, so E can
be evaluated along it (the paper's Fig. 4); E of the interpolant is
:math:`A_6` times the collocation residual, zero at the collocation points
and small between them.
"""

from __future__ import annotations

import contextlib
import io
import re
import time

import numpy as np

from armtraj._basis._generated import euler_poisson as gen
from armtraj.baselines._common import (
    BaselineResult,
    FunctionTrajectory,
    accurate_cost,
    angle_jerk_derivs,
    boundary_error,
    check_inputs,
    ep_certificate,
    params,
)

__all__ = ["newton_like"]

_STATUS = {0: "converged", 1: "max-nodes", 2: "singular-jacobian", 3: "bc-not-satisfied"}


def _split(a):
    """A4, A5, A6 (2, 2, m) and R (2, m) from ep_affine's output."""
    m = a.shape[1:]
    return (a[0:4].reshape((2, 2) + m), a[4:8].reshape((2, 2) + m), a[8:12].reshape((2, 2) + m), a[12:14])


def _derivs_q(y, T):
    """q[n, joint, point] (physical time) for n = 0..5 from the normalized state y (12, m)."""
    q = y.reshape(6, 2, -1)
    return q * (T ** -np.arange(6.0))[:, None, None]


def _theta6(p, q):
    """θ⁽⁶⁾ (2, m) from q (6, 2, m) by the affine form of E."""
    A4, A5, A6, R = _split(gen.ep_affine(p, q))
    rhs = np.einsum("ijm,jm->im", A4, q[4]) + np.einsum("ijm,jm->im", A5, q[5]) + R
    return -np.linalg.solve(np.moveaxis(A6, -1, 0), rhs.T[..., None])[..., 0].T


def newton_like(
    arm,
    plane,
    theta_start,
    theta_end,
    duration,
    B,
    *,
    nodes: int = 21,
    tol: float = 1e-5,
    max_nodes: int = 5000,
    bc_tol: float = 1e-8,
    samples: int = 101,
) -> BaselineResult:
    r"""Newton's method (collocation, scipy's solve_bvp) on the Euler–Poisson boundary-value problem.

    Parameters
    ----------
    arm : Arm, preset name or TOML path, or None (the default arm)
    plane : {"horizontal", "sagittal"}
    theta_start, theta_end : array_like (2,)
        Joint angles at rest at t = 0 and t = T (rad); elbow in (0, π).
    duration : float
        T (s).
    B : array_like (2, 2), "table" or "none"
        Constant viscosity (N·m·s/rad); zeros (``"none"``) for the torque-change
        criterion.
    nodes : int
        Points of the initial uniform mesh (the angle-jerk start is sampled on it).
    tol : float
        solve_bvp's tolerance on the relative collocation residuals; also the
        bound that the largest final residual must meet.
    max_nodes : int
        Mesh size at which solve_bvp gives up (status ``max-nodes``).
    bc_tol : float
        Tolerance on the boundary conditions (normalized units: rad, T·rad/s, T²·rad/s²).
    samples : int
        Uniform samples in ``t``/``theta``.

    Returns
    -------
    BaselineResult
        ``method="newton-like"``; ``history`` is solve_bvp's largest relative
        collocation residual after each mesh iteration; ``info`` holds
        solve_bvp's ``bvp_status``, ``bvp_message``, ``n_nodes`` and
        ``max_rms_residual``. ``ep_residual_max``/``ep_residual_rel`` and
        :meth:`BaselineResult.ep_values` give E along the collocation interpolant.
    """
    from scipy.integrate import solve_bvp

    t0 = time.perf_counter()
    arm, plane, ths, thf, T, B = check_inputs(arm, plane, theta_start, theta_end, duration, B)
    p = params(arm, plane, B)
    scale6 = T**6

    def fun(s, y):
        q = _derivs_q(y, T)
        return np.concatenate([y[2:], scale6 * _theta6(p, q)], axis=0)

    def fun_jac(s, y):
        q = _derivs_q(y, T)
        m = y.shape[1]
        J = np.zeros((12, 12, m))
        idx = np.arange(10)
        J[idx, idx + 2] = 1.0
        q7 = np.concatenate([q, _theta6(p, q)[None]], axis=0)
        jac = gen.ep_jac(p, q7)  # (7, 2, 2, m): dE_i/dθ_j^(n)
        A6 = np.moveaxis(jac[6], -1, 0)  # (m, 2, 2)
        for n in range(6):
            d = -np.linalg.solve(A6, np.moveaxis(jac[n], -1, 0))  # dθ6/dθ^(n), (m, 2, 2)
            J[10:12, 2 * n : 2 * n + 2] = np.moveaxis(d, 0, -1) * T ** (6 - n)
        return J

    def bc(ya, yb):
        return np.concatenate([ya[0:2] - ths, ya[2:6], yb[0:2] - thf, yb[2:6]])

    Ja = np.zeros((12, 12))
    Ja[np.arange(6), np.arange(6)] = 1.0
    Jb = np.zeros((12, 12))
    Jb[np.arange(6, 12), np.arange(6)] = 1.0

    def bc_jac(ya, yb):
        return Ja, Jb

    s0 = np.linspace(0.0, 1.0, max(int(nodes), 3))
    y0 = (angle_jerk_derivs(ths, thf, 1.0, s0, 5)).transpose(0, 2, 1).reshape(12, -1)
    buf = io.StringIO()
    with np.errstate(all="ignore"), contextlib.redirect_stdout(buf):
        try:
            sol = solve_bvp(
                fun, bc, s0, y0, fun_jac=fun_jac, bc_jac=bc_jac, tol=tol, max_nodes=int(max_nodes), verbose=2
            )
            err = None
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:  # pragma: no cover
            sol, err = None, exc
    history = _parse_history(buf.getvalue())

    info = dict(nodes=int(nodes), tol=tol, max_nodes=int(max_nodes), bc_tol=bc_tol)
    if sol is None:
        status, message, niter = "error", f"solve_bvp raised {type(err).__name__}: {err}", 0
        traj = None
    else:
        niter = int(sol.niter)
        rms = float(np.max(sol.rms_residuals)) if sol.rms_residuals is not None and len(sol.rms_residuals) else np.inf
        bcres = float(np.max(np.abs(bc(sol.y[:, 0], sol.y[:, -1]))))
        finite = bool(np.all(np.isfinite(sol.y)))
        info.update(
            bvp_status=int(sol.status),
            bvp_message=str(sol.message),
            n_nodes=int(sol.x.size),
            max_rms_residual=rms,
            bc_residual=bcres,
        )
        status = _STATUS.get(int(sol.status), f"status-{sol.status}")
        message = f"solve_bvp: {sol.message} (status {sol.status}, {sol.x.size} nodes, max residual {rms:.3g})"
        if sol.status == 0:
            if not finite:
                status = "diverged"
                message += "; the solution is not finite"
            elif not rms <= tol:
                status = "residual-too-large"
                message += f"; largest residual {rms:.3g} > tol {tol:.3g}"
            elif not bcres <= bc_tol:
                status = "bc-not-satisfied"
                message += f"; boundary residual {bcres:.3g} > bc_tol {bc_tol:.3g}"
        traj = _trajectory(sol, arm, plane, T, B) if finite else None

    converged = status == "converged"
    if traj is not None:
        cost = accurate_cost(traj, B)
        tt = traj.sample_times(samples)
        theta = traj.theta(tt)
        berr = boundary_error(traj, ths, thf)
        try:
            ep_max, ep_rel = ep_certificate(traj, B)
        except np.linalg.LinAlgError:  # pragma: no cover - singular inertia cannot occur for a real arm
            ep_max = ep_rel = None
    else:
        cost, ep_max, ep_rel, berr = float("nan"), None, None, float("nan")
        tt = np.linspace(0.0, T, samples)
        theta = np.full((samples, 2), np.nan)
        traj = FunctionTrajectory(arm, plane, T, lambda t, o: np.full((o + 1, len(t), 2), np.nan), 6, viscosity=B)
    return BaselineResult(
        method="newton-like",
        converged=converged,
        status=status,
        message=message,
        iterations=niter,
        cost=cost,
        t=tt,
        theta=theta,
        trajectory=traj,
        arm=arm,
        plane=plane,
        duration=T,
        viscosity=B,
        solve_time_s=time.perf_counter() - t0,
        history=history,
        history_label="largest relative collocation residual after each solve_bvp mesh iteration",
        boundary_error=berr,
        ep_residual_max=ep_max,
        ep_residual_rel=ep_rel,
        info=info,
    )


def _trajectory(sol, arm, plane, T, B) -> FunctionTrajectory:
    """θ..θ⁽⁶⁾ in physical time from solve_bvp's cubic interpolant (θ⁽⁶⁾ from its derivative)."""
    interp = sol.sol
    scale = T ** -np.arange(7.0)

    def derivs(t, order):
        s = np.asarray(t, float) / T
        y = interp(s).reshape(6, 2, -1)
        if order == 6:
            y = np.concatenate([y, interp(s, 1)[10:12].reshape(1, 2, -1)], axis=0)
        q = y[: order + 1] * scale[: order + 1, None, None]
        return np.moveaxis(q, 2, 1)  # (order+1, n, 2)

    return FunctionTrajectory(arm, plane, T, derivs, 6, breakpoints=sol.x * T, viscosity=B)


_ROW = re.compile(r"^\s*(\d+)\s+([-+0-9.eEinfa]+)\s+([-+0-9.eEinfa]+)\s+(\d+)\s+(\d+)\s*$")


def _parse_history(text: str) -> list:
    """solve_bvp's per-iteration largest relative residual, from its verbose table."""
    out = []
    for line in text.splitlines():
        m = _ROW.match(line)
        if m:
            try:
                out.append(float(m.group(2)))
            except ValueError:  # pragma: no cover
                pass
    return out
