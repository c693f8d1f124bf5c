r"""FIRM, the forward–inverse relaxation model (Wada & Kawato 1993; Fig. 2 of Wada & Kawato 2004).

What the papers say
    FIRM "consists of a Forward Dynamics Model (FDM) and an Inverse Dynamics
    Model (IDM)", with "a mechanism for smoothly updating the torque command
    and a mechanism for generating the compensatory trajectory needed to
    satisfy the boundary conditions"; the minimum commanded torque change
    trajectory through via points at given times "is obtained by repeating
    Steps 1 to 4 of Fig. 2", Step 2 being the smoothing of the commanded
    torque and Step 4 the compensation of the errors (2004, Section 2). The
    smoothing operator, the shape of the compensation and the step sizes are
    not given. This module is a reconstruction; the choices are marked.

The problem in torque space
    A rest-to-rest movement from θ_s is fixed by its torque command τ(t) and
    the forward dynamics. Rest at the ends fixes the end torques,
    τ(0) = gG(θ_s) and τ(T) = gG(θ_f) (Eq. 7 with zero velocity and
    acceleration); the remaining conditions are Φ(τ) = 0, the errors of the
    forward-dynamics trajectory: θ(T) − θ_f, θ'(T) and θ(t_v) − θ_v at each
    via point (θ''(T) = 0 then follows from τ(T)). The cost is
    :math:`C = \tfrac12\int\lvert\dot\tau\rvert^2dt`.

Discretization *(choice)*
    τ is piecewise linear on a grid of about ``n_grid`` intervals that has the
    via times as nodes, so C is exact: :math:`\tfrac12\sum_k\lvert\Delta\tau_k\rvert^2/h_k`.
    The FDM is classical Runge–Kutta (``substeps`` steps per interval) of Eq. (7)
    together with its variational equations, which give the sensitivities
    :math:`\nabla\Phi_j = \partial\Phi_j/\partial\tau_k` of the errors to the
    nodal torques.

One FIRM cycle, from a command τ whose FDM trajectory meets every condition
    0. (once) IDM: τ is the inverse dynamics of the minimum angle-jerk
       trajectory through the via points, made feasible by Step 4.
    1. FDM: the trajectory of τ and the sensitivities ∇Φ_j.
    2. Smoothing *(choice)*: relax τ toward the smoothest command with the
       same end torques, the linear-in-time τ_lin:
       :math:`\tilde\tau = \tau - \varepsilon(\tau - \tau_{lin})`. This is a
       steepest-descent step of C in the metric of C itself (the
       :math:`H^1_0` metric), ε = ``relaxation``.
    3. FDM of τ̃: its trajectory misses the end and via conditions by Φ(τ̃).
    4. Compensation *(choice)*: the compensatory command is a combination of
       the shapes :math:`g_j = K^{-1}\nabla\Phi_j` (K the stiffness matrix of
       C: the smoothest command change that moves error j), with coefficients
       found by Newton's method on the errors (each step an FDM run) until
       every condition holds to ``bc_tol`` — the compensatory trajectory. The
       new command τ ← τ̃ + Σ μ_j g_j is again feasible (its FDM trajectory
       passes through the via points and ends at rest at θ_f); its torque is
       what the IDM returns for that trajectory. If the compensation fails
       (the smoothed command's trajectory strays too far for Newton), the
       cycle is retried with ε halved; after a success ε grows by 1.25, up to
       ``relaxation`` *(choice)*.

    At a fixed point, ε(τ − τ_lin) = Σ μ_j g_j, i.e. Kτ = Σ (μ_j/ε) ∇Φ_j:
    exactly the optimality (KKT) condition of the discretized problem, so the
    cycles approach the minimum commanded torque change trajectory through
    the via points, and every cycle's cost is that of an admissible
    trajectory (an upper bound of the optimum, up to the discretization).
    The iteration stops when the relative change of the cost between cycles
    is below ``tol`` for ``patience`` cycles, or after ``iterations`` cycles.
"""

from __future__ import annotations

import math
import time

import numpy as np

from armtraj._model.dynamics import forward_dynamics, inverse_dynamics, torque_constants
from armtraj._errors import InputError
from armtraj._model.kinematics import check_elbow
from armtraj._basis.jacobi import hermite_basis
from armtraj.baselines._common import (
    angle_jerk_derivs,
    BaselineResult,
    boundary_error,
    check_inputs,
    FunctionTrajectory,
)
from armtraj._solvers.via import solve_via

__all__ = ["firm"]


def _grid(knots: np.ndarray, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (about n_grid intervals, every knot a node) and the node index of each knot."""
    T = knots[-1]
    nodes, idx = [knots[0]], [0]
    for a, b in zip(knots[:-1], knots[1:]):
        n = max(2, int(round(n_grid * (b - a) / T)))
        nodes.extend(np.linspace(a, b, n + 1)[1:])
        idx.append(len(nodes) - 1)
    return np.asarray(nodes), np.asarray(idx)


class _FDM:
    """Forward dynamics of a piecewise-linear torque command with RK4, and the sensitivities of the end/via errors.

    Eq. (7) and its derivatives are evaluated for one state at a time in Python floats (the 2 x 2
    mass matrix inverted in closed form): a FIRM solve evaluates them about 10^5 times, and as
    NumPy calls on 2-vectors their overhead was four fifths of its time.
    """

    def __init__(self, arm, plane, B, nodes, ths, substeps):
        self.nodes = nodes
        self.ths = ths
        self.sub = max(int(substeps), 1)
        # the constants of Eq. (7): M = [[a + 2b cos θ2, d + b cos θ2], [d + b cos θ2, d]], G's k1, k2, g
        self._a, self._b, self._d, self._k1, self._k2, self.g = torque_constants(arm, plane).tolist()
        self._Bf = tuple(np.asarray(B, dtype=float).ravel().tolist())

    def _accel(self, th1, th2, w1, w2, t1, t2):
        """θ'' (two floats) for torques t1, t2, and the trigonometric terms and M⁻¹ the sensitivities reuse."""
        a, b, d, k1, k2, g = self._a, self._b, self._d, self._k1, self._k2, self.g
        B11, B12, B21, B22 = self._Bf
        try:
            s1, s2, c2, s12 = math.sin(th1), math.sin(th2), math.cos(th2), math.sin(th1 + th2)
        except ValueError:
            # an infinite angle (a diverging command): NaN, as NumPy gave, which the cycle then rejects
            return math.nan, math.nan, (math.nan,) * 5
        # bias β = h + Bθ' + gG;  M θ'' = τ - β
        r1 = t1 - (-b * s2 * (2 * w1 + w2) * w2 + B11 * w1 + B12 * w2 + g * (k1 * s1 + k2 * s12))
        r2 = t2 - (b * s2 * w1 * w1 + B21 * w1 + B22 * w2 + g * k2 * s12)
        m11, m12 = a + 2 * b * c2, d + b * c2
        det = m11 * d - m12 * m12
        i11, i12, i22 = d / det, -m12 / det, m11 / det  # M⁻¹ (symmetric)
        return i11 * r1 + i12 * r2, i12 * r1 + i22 * r2, (s2, c2, i11, i12, i22)

    def _f(self, x, tau):
        th1, th2, w1, w2 = x.tolist()
        acc1, acc2, _ = self._accel(th1, th2, w1, w2, float(tau[0]), float(tau[1]))
        return np.array((w1, w2, acc1, acc2))

    def _fs(self, x, S, tau, phi, k):
        """State derivative and sensitivity derivative; S (4, N+1, 2) = ∂x/∂τ_nodes; phi the hat weights of k, k+1."""
        th1, th2, w1, w2 = x.tolist()
        acc1, acc2, (s2, c2, i11, i12, i22) = self._accel(th1, th2, w1, w2, float(tau[0]), float(tau[1]))
        b, g, k1, k2 = self._b, self.g, self._k1, self._k2
        B11, B12, B21, B22 = self._Bf
        if math.isnan(s2):  # an infinite angle (see _accel): NaN sensitivities too
            c1 = c12 = math.nan
        else:
            c1, c12 = math.cos(th1), math.cos(th1 + th2)
        # ∂β/∂θ, ∂β/∂θ' and ∂M/∂θ2 θ'' (∂M/∂θ2 = [[-2b s2, -b s2], [-b s2, 0]])
        p11, p12 = g * (k1 * c1 + k2 * c12), -b * c2 * (2 * w1 + w2) * w2 + g * k2 * c12
        p21, p22 = g * k2 * c12, b * c2 * w1 * w1 + g * k2 * c12
        q11, q12 = -2 * b * s2 * w2 + B11, -2 * b * s2 * (w1 + w2) + B12
        q21, q22 = 2 * b * s2 * w1 + B21, B22
        e1, e2 = -b * s2 * (2 * acc1 + acc2), -b * s2 * acc1
        # ∂θ''/∂θ = -M⁻¹ (∂β/∂θ + [0, ∂M/∂θ2 θ'']),  ∂θ''/∂θ' = -M⁻¹ ∂β/∂θ'
        a11, a12 = -(i11 * p11 + i12 * p21), -(i11 * (p12 + e1) + i12 * (p22 + e2))
        a21, a22 = -(i12 * p11 + i22 * p21), -(i12 * (p12 + e1) + i22 * (p22 + e2))
        v11, v12 = -(i11 * q11 + i12 * q21), -(i11 * q12 + i12 * q22)
        v21, v22 = -(i12 * q11 + i22 * q21), -(i12 * q12 + i22 * q22)
        dS = np.empty_like(S)
        dS[:2] = S[2:]
        dS[2] = a11 * S[0] + a12 * S[1] + v11 * S[2] + v12 * S[3]
        dS[3] = a21 * S[0] + a22 * S[1] + v21 * S[2] + v22 * S[3]
        p0, p1 = phi
        dS[2, k, 0] += i11 * p0
        dS[2, k, 1] += i12 * p0
        dS[3, k, 0] += i12 * p0
        dS[3, k, 1] += i22 * p0
        dS[2, k + 1, 0] += i11 * p1
        dS[2, k + 1, 1] += i12 * p1
        dS[3, k + 1, 0] += i12 * p1
        dS[3, k + 1, 1] += i22 * p1
        return np.array((w1, w2, acc1, acc2)), dS

    def run(self, tau, sens=True):
        """States x (N+1, 4) at the nodes and, if ``sens``, S (N+1, 4, N+1, 2) = ∂x(t_n)/∂τ_k."""
        nodes = self.nodes
        N = len(nodes) - 1
        x = np.concatenate([self.ths, np.zeros(2)])
        xs = np.empty((N + 1, 4))
        xs[0] = x
        S = np.zeros((4, N + 1, 2))
        Ss = np.zeros((N + 1, 4, N + 1, 2)) if sens else None
        for k in range(N):
            h = (nodes[k + 1] - nodes[k]) / self.sub
            for m in range(self.sub):
                s0 = m / self.sub
                # torque and hat weights at the RK4 stage times (linear inside the interval)
                ss = (s0, s0 + 0.5 / self.sub, s0 + 0.5 / self.sub, s0 + 1.0 / self.sub)
                taus = [(1 - s) * tau[k] + s * tau[k + 1] for s in ss]
                if sens:
                    k1, l1 = self._fs(x, S, taus[0], (1 - ss[0], ss[0]), k)
                    k2, l2 = self._fs(x + h / 2 * k1, S + h / 2 * l1, taus[1], (1 - ss[1], ss[1]), k)
                    k3, l3 = self._fs(x + h / 2 * k2, S + h / 2 * l2, taus[2], (1 - ss[2], ss[2]), k)
                    k4, l4 = self._fs(x + h * k3, S + h * l3, taus[3], (1 - ss[3], ss[3]), k)
                    S = S + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
                else:
                    k1 = self._f(x, taus[0])
                    k2 = self._f(x + h / 2 * k1, taus[1])
                    k3 = self._f(x + h / 2 * k2, taus[2])
                    k4 = self._f(x + h * k3, taus[3])
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xs[k + 1] = x
            if sens:
                Ss[k + 1] = S
        return xs, Ss


def _stiffness(nodes):
    """Stiffness matrix of C = ½Σ|Δτ|²/h on the interior nodes (n_int, n_int) for one joint."""
    h = np.diff(nodes)
    n = len(nodes) - 2
    K = np.zeros((n, n))
    i = np.arange(n)
    K[i, i] = 1 / h[:-1] + 1 / h[1:]
    K[i[:-1], i[:-1] + 1] = K[i[:-1] + 1, i[:-1]] = -1 / h[1:-1]
    return K


def firm(
    arm,
    plane,
    theta_start,
    theta_end,
    duration,
    B,
    *,
    via_times=(),
    via_thetas=(),
    iterations: int = 30,
    relaxation: float = 0.5,
    n_grid: int = 100,
    substeps: int = 2,
    tol: float = 1e-8,
    patience: int = 2,
    bc_tol: float = 1e-10,
    max_newton: int = 12,
    samples: int = 101,
) -> BaselineResult:
    r"""FIRM: forward dynamics, smoothing of the torque command, compensation of the errors, repeated.

    Parameters
    ----------
    arm, plane, theta_start, theta_end, duration, B
        As for :func:`newton_like` (rad, s, N·m·s/rad).
    via_times : array_like (n_via,)
        Times (s) strictly inside (0, T), increasing.
    via_thetas : array_like (n_via, 2)
        Postures (rad) the trajectory passes through at ``via_times``.
    iterations : int
        Largest number of FIRM cycles (Steps 1–4).
    relaxation : float
        ε of the smoothing step, in (0, 1]: the fraction by which the command
        relaxes toward the linear-in-time torque each cycle.
    n_grid : int
        About this many intervals of the piecewise-linear torque (via times are nodes).
    substeps : int
        RK4 steps per interval in the forward dynamics.
    tol, patience : float, int
        Stop (converged) when the relative change of the cost is below ``tol``
        for ``patience`` consecutive cycles.
    bc_tol : float
        The compensation (Newton on the errors) runs until every end/via error is
        below this (rad, and rad/s times T).
    max_newton : int
        Newton steps allowed per compensation.
    samples : int
        Uniform samples in ``t``/``theta``.

    Returns
    -------
    BaselineResult
        ``method="firm"``; ``cost_history`` is the cost of each cycle's
        (admissible) trajectory, the first entry that of the compensated start;
        ``history`` the relative cost change per cycle (the stopping quantity);
        ``info`` holds the settings, ``newton_steps`` per compensation, the
        largest remaining error ``max_error`` and the ``relaxation_used`` of each cycle.
    """
    t_start = time.perf_counter()
    arm, plane, ths, thf, T, B = check_inputs(arm, plane, theta_start, theta_end, duration, B)
    vt = np.asarray(via_times, float).ravel()
    vth = np.asarray(via_thetas, float).reshape(-1, 2) if np.size(via_thetas) else np.zeros((0, 2))
    if len(vt) != len(vth):
        raise InputError(f"via_times and via_thetas: {len(vt)} times for {len(vth)} postures")
    if len(vt) and (np.any(np.diff(vt) <= 0) or vt[0] <= 0 or vt[-1] >= T):
        raise InputError(f"via_times: expected increasing times strictly inside (0, {T:g}) s, got {vt.tolist()}")
    vth = np.stack([check_elbow(v, f"via_thetas[{k}]") for k, v in enumerate(vth)]) if len(vth) else vth
    if not 0 < relaxation <= 1:
        raise InputError(f"relaxation: expected a number in (0, 1], got {relaxation!r}")
    knots = np.concatenate([[0.0], vt, [T]])
    nodes, kidx = _grid(knots, max(int(n_grid), 4))
    N = len(nodes) - 1
    fdm = _FDM(arm, plane, B, nodes, ths, substeps)

    # constraint rows: (node index, state component, target): θ at via points, θ and θ' at T
    rows = []
    for v, k in enumerate(kidx[1:-1]):
        rows += [(k, 0, vth[v, 0]), (k, 1, vth[v, 1])]
    rows += [(N, 0, thf[0]), (N, 1, thf[1]), (N, 2, 0.0), (N, 3, 0.0)]
    r_node = np.array([r[0] for r in rows])
    r_comp = np.array([r[1] for r in rows])
    r_target = np.array([r[2] for r in rows])
    r_scale = np.where(r_comp >= 2, T, 1.0)  # velocities in rad/s times T

    def errors(xs):
        return (xs[r_node, r_comp] - r_target) * r_scale

    def jac(Ss):
        """∂Φ/∂τ_interior, (n_c, n_int * 2) (interior nodes, joint-minor)."""
        J = Ss[r_node, r_comp][:, 1:-1, :] * r_scale[:, None, None]
        return J.reshape(len(rows), -1)

    K = _stiffness(nodes)
    Kinv = np.linalg.inv(K)
    tau_s = inverse_dynamics(arm, ths, np.zeros(2), np.zeros(2), plane, B)
    tau_f = inverse_dynamics(arm, thf, np.zeros(2), np.zeros(2), plane, B)
    lin = (nodes / T)[:, None]
    tau_lin = (1 - lin) * tau_s + lin * tau_f

    def cost(tau):
        return 0.5 * float(np.sum(np.diff(tau, axis=0) ** 2 / np.diff(nodes)[:, None]))

    def shapes(J):
        """g_j = K⁻¹∇Φ_j as full (N+1, 2) commands (zero at the ends), (n_c, N+1, 2)."""
        G = np.zeros((len(rows), N + 1, 2))
        G[:, 1:-1, :] = np.einsum("ab,cbj->caj", Kinv, J.reshape(len(rows), N - 1, 2))
        return G

    def compensate(tau, G, J):
        """Newton (chord) on μ: FDM(τ + Σμ_j g_j) meets every condition.

        The Jacobian ∂Φ/∂μ = J·G is that of the last feasible command (chord method; each step one FDM
        run without sensitivities); steps are halved until the errors shrink. Returns
        (τ, xs, Ss, steps, max error), Ss the sensitivities of the returned command.
        """
        mu = np.zeros(len(rows))
        Jg = np.einsum("cn,dn->cd", J, G[:, 1:-1, :].reshape(len(rows), -1))
        xs, _ = fdm.run(tau, sens=False)
        e = errors(xs)
        steps = 0
        while np.max(np.abs(e)) > bc_tol and steps < max_newton:
            try:
                dmu = np.linalg.solve(Jg, -e)
            except np.linalg.LinAlgError:
                break
            lam = 1.0
            for _ in range(6):
                xs_c, _ = fdm.run(tau + np.tensordot(mu + lam * dmu, G, axes=1), sens=False)
                e_c = errors(xs_c)
                if np.all(np.isfinite(e_c)) and np.max(np.abs(e_c)) < np.max(np.abs(e)):
                    break
                lam *= 0.5
            else:
                break
            mu = mu + lam * dmu
            xs, e = xs_c, e_c
            steps += 1
        new = tau + np.tensordot(mu, G, axes=1)
        xs, Ss = fdm.run(new, sens=True)
        return new, xs, Ss, steps, float(np.max(np.abs(errors(xs))))

    # Step 0: the IDM torque of the angle-jerk plan through the via points, made feasible by a compensation
    tau0 = _initial_torque(arm, plane, B, ths, thf, T, vt, vth, nodes)
    tau0[0], tau0[-1] = tau_s, tau_f
    with np.errstate(all="ignore"):
        xs0, Ss0 = fdm.run(tau0)
        J0 = jac(Ss0)
        tau, xs, Ss, nst, err = compensate(tau0, shapes(J0), J0)
    costs, hist, newton_steps, max_err = [cost(tau)], [], [nst], [err]
    status, message, it, quiet = "max-iter", "", 0, 0
    ok = err <= bc_tol
    if not ok:
        status, message = "compensation-failed", f"the start could not be made feasible (error {err:.3g})"
    eps, eps_hist = float(relaxation), []
    with np.errstate(all="ignore"):
        for it in range(1, int(iterations) + 1 if ok else 1):
            J = jac(Ss)  # Step 1: sensitivities at the current command
            for _ in range(8):
                tau_smooth = tau - eps * (tau - tau_lin)  # Step 2: smoothing
                new, xs_n, Ss_n, nst, err = compensate(tau_smooth, shapes(J), J)  # Steps 3-4
                if err <= bc_tol and np.all(np.isfinite(new)):
                    break
                eps *= 0.5  # too large a relaxation: the FDM
                #                                                     trajectory strays too far to compensate
            newton_steps.append(nst)
            max_err.append(err)
            eps_hist.append(eps)
            if not (err <= bc_tol and np.all(np.isfinite(new))):
                status, message = (
                    "compensation-failed",
                    (f"cycle {it}: the compensation left an error of {err:.3g} after {nst} Newton steps"),
                )
                break
            tau, xs, Ss = new, xs_n, Ss_n
            eps = min(float(relaxation), 1.25 * eps)
            costs.append(cost(tau))
            rel = abs(costs[-1] - costs[-2]) / max(abs(costs[-1]), 1e-300)
            hist.append(rel)
            quiet = quiet + 1 if rel < tol else 0
            if quiet >= patience:
                status = "converged"
                message = f"relative cost change below {tol:.3g} for {patience} cycles after {it} cycles"
                break
    if status == "max-iter":
        message = (
            f"{iterations} cycles without meeting the stopping rule (last relative change {hist[-1]:.3g})"
            if hist
            else "no cycles run"
        )
    traj = _trajectory(arm, plane, T, B, nodes, xs, tau)
    tt = traj.sample_times(samples)
    via_err = float(np.max(np.abs(xs[kidx[1:-1], :2] - vth))) if len(vt) else 0.0
    info = dict(
        relaxation=relaxation,
        n_grid=N,
        substeps=int(substeps),
        tol=tol,
        patience=int(patience),
        bc_tol=bc_tol,
        newton_steps=newton_steps,
        max_error=max_err,
        relaxation_used=eps_hist,
        nodes=nodes,
    )
    return BaselineResult(
        method="firm",
        converged=status == "converged",
        status=status,
        message=message,
        iterations=it if ok else 0,
        cost=costs[-1],
        t=tt,
        theta=traj.theta(tt),
        trajectory=traj,
        arm=arm,
        plane=plane,
        duration=T,
        viscosity=B,
        solve_time_s=time.perf_counter() - t_start,
        history=hist,
        history_label="relative change of the cost between FIRM cycles",
        cost_history=costs,
        boundary_error=boundary_error(traj, ths, thf),
        via_times=vt,
        via_thetas=vth,
        via_error=via_err,
        info=info,
    )


def _initial_torque(arm, plane, B, ths, thf, T, vt, vth, nodes):
    """IDM of the minimum angle-jerk plan (through the via points at their times) at the nodes."""
    if len(vt):
        r = solve_via(
            "angle-jerk",
            start_angles=ths,
            end_angles=thf,
            duration=T,
            via_angles=vth,
            via_times=vt,
            plane=plane,
            arm=arm,
            viscosity="none",
        )
        q = r.trajectory.derivatives(nodes, 2)
    else:
        q = angle_jerk_derivs(ths, thf, T, nodes, 2)
    return inverse_dynamics(arm, q[0], q[1], q[2], plane, B)


def _trajectory(arm, plane, T, B, nodes, xs, tau) -> FunctionTrajectory:
    """The FDM trajectory as quintic Hermite interpolation of (θ, θ', θ'') at the nodes (θ'' from the FDM)."""
    acc = forward_dynamics(arm, xs[:, :2], xs[:, 2:], tau, plane, B)
    st = np.stack([xs[:, :2], xs[:, 2:], acc], axis=1)  # (N+1, 3, 2)

    def derivs(t, order):
        t = np.asarray(t, float)
        j = np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2)
        h = nodes[j + 1] - nodes[j]
        s = (t - nodes[j]) / h
        Hb = hermite_basis(s, order)  # (order+1, n, 6)
        pw = h[:, None] ** np.arange(3)  # (n, 3)
        w = np.concatenate([st[j] * pw[:, :, None], st[j + 1] * pw[:, :, None]], axis=1)  # (n, 6, 2)
        val = np.einsum("onr,nrj->onj", Hb, w)
        return val * (h[None, :, None] ** -np.arange(order + 1.0)[:, None, None])

    return FunctionTrajectory(arm, plane, T, derivs, 3, breakpoints=nodes, viscosity=B)
