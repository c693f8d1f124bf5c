"""Independent CasADi/IPOPT reference solver for the arm torque-change model.

This module is a test helper.  It deliberately does not import ``armtraj``: the
dynamics are written here from Wada et al. (2001), Eq. 7, and the problem is
solved by direct orthogonal collocation (Gauss-Legendre points) with IPOPT, so
it can cross-check the spectral solver of the main package.

The optimal control problem is

    minimise  C = 1/2 * int_0^T |d tau / dt|^2 dt

subject to rest-to-rest boundary conditions and, optionally, interior via-point
position constraints.  The states are ``(theta, theta', theta'')`` and the
control is ``theta'''``; ``d tau / dt`` is formed by the chain rule on the
CasADi torque expression (``casadi.jacobian``), not by a hand derivation.

Internally time is normalised to ``s = t / T`` in ``[0, 1]`` and derivatives are
scaled accordingly (``q' = T theta'``, ...), so that the NLP is equally well
conditioned for every duration.  The horizon is split into ``n_via + 1``
segments at the via times (so via points are mesh nodes), each with the same
number of intervals; every (normalised) interval length is an NLP parameter,
so a built problem is re-solved for new durations, via times or mesh grading
without rebuilding.  By default the intervals are Chebyshev-graded within each
segment, which resolves the viscous boundary layers of long movements.

Accuracy of the defaults (``n_intervals=80``, ``degree=5``, full grading),
measured against ``n_intervals=160, degree=7`` over durations 0.25-2 s, both
planes, B = 0 / table / large viscosity and reaches with elbow angles
20-160 deg: worst relative cost error about 2e-11.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
from scipy.optimize import brentq

__all__ = [
    "DEFAULT_ARM",
    "TABLE_B",
    "GRAVITY",
    "DEFAULT_N_INTERVALS",
    "DEFAULT_DEGREE",
    "DEFAULT_GRADING",
    "ReferenceTC",
    "torque",
    "gomi_osu_B",
    "mean_abs_torque",
    "evaluate_trajectory",
    "reference_cost",
]

#: Default arm parameters (SI units).
DEFAULT_ARM = {
    "M1": 1.4950,
    "M2": 1.0600,
    "L1": 0.2750,
    "L2": 0.3570,
    "S1": 0.1130,
    "S2": 0.1600,
    "I1": 0.0294,
    "I2": 0.0405,
}

#: "Table" viscosity matrix (N m s / rad).
TABLE_B = np.array([[0.70, 0.18], [0.18, 0.80]])

#: Gravitational acceleration used in the sagittal plane (m / s^2).
GRAVITY = 9.8

#: Default number of collocation intervals (total over all segments).
DEFAULT_N_INTERVALS = 80

#: Default collocation degree (number of Gauss-Legendre points per interval).
DEFAULT_DEGREE = 5

#: Default mesh grading (see :meth:`ReferenceTC.solve`).
DEFAULT_GRADING = 1.0

_ARM_KEYS = ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")

# Gomi-Osu viscosity rule coefficients.
_GO_B11 = (0.63, 0.095)
_GO_B12 = (0.175, 0.0375)
_GO_B22 = (0.76, 0.185)


# ----------------------------------------------------------------------------
# Dynamics
# ----------------------------------------------------------------------------
def _torque_expr(th, dth, ddth, arm, B, g, cos, sin):
    """Joint torques of Wada et al. (2001), Eq. 7, for any array-like backend."""
    M1, M2, L1, _L2, S1, S2, I1, I2 = arm
    B11, B12, B21, B22 = B
    c2 = cos(th[1])
    s2 = sin(th[1])
    s1 = sin(th[0])
    s12 = sin(th[0] + th[1])
    h = M2 * L1 * S2
    tau1 = (
        (I1 + I2 + 2 * h * c2 + M2 * L1**2) * ddth[0]
        + (I2 + h * c2) * ddth[1]
        - h * (2 * dth[0] + dth[1]) * dth[1] * s2
        + B11 * dth[0]
        + B12 * dth[1]
        + g * ((M1 * S1 + M2 * L1) * s1 + M2 * S2 * s12)
    )
    tau2 = (
        (I2 + h * c2) * ddth[0] + I2 * ddth[1] + h * dth[0] ** 2 * s2 + B22 * dth[1] + B21 * dth[0] + g * M2 * S2 * s12
    )
    return tau1, tau2


def torque(arm, theta, dtheta, ddtheta, B=None, g=0.0):
    """Joint torques of the two-link arm (numpy).

    Parameters
    ----------
    arm : dict
        Arm parameters with keys ``M1 M2 L1 L2 S1 S2 I1 I2`` (SI).
    theta, dtheta, ddtheta : array_like, shape (..., 2)
        Joint angles (rad), velocities (rad/s) and accelerations (rad/s^2).
    B : array_like, shape (2, 2), optional
        Viscosity matrix (N m s / rad); zeros if omitted.
    g : float, optional
        Gravitational acceleration (0 in the horizontal plane).

    Returns
    -------
    ndarray, shape (..., 2)
        Joint torques (N m).
    """
    th = np.moveaxis(np.asarray(theta, float), -1, 0)
    dth = np.moveaxis(np.asarray(dtheta, float), -1, 0)
    ddth = np.moveaxis(np.asarray(ddtheta, float), -1, 0)
    Bm = np.zeros((2, 2)) if B is None else np.asarray(B, float)
    a = [float(arm[k]) for k in _ARM_KEYS]
    b = (Bm[0, 0], Bm[0, 1], Bm[1, 0], Bm[1, 1])
    t1, t2 = _torque_expr(th, dth, ddth, a, b, g, np.cos, np.sin)
    return np.stack(np.broadcast_arrays(t1, t2), axis=-1)


def gomi_osu_B(tma):
    """Viscosity matrix of the Gomi-Osu rule.

    Parameters
    ----------
    tma : array_like, shape (2,)
        Time means of ``|tau_1|`` and ``|tau_2|`` (N m), computed with B = 0.

    Returns
    -------
    ndarray, shape (2, 2)
        ``B11 = 0.63 + 0.095 tma1``, ``B12 = B21 = 0.175 + 0.0375 tma2``,
        ``B22 = 0.76 + 0.185 tma2``.
    """
    tma1, tma2 = (float(v) for v in tma)
    b12 = _GO_B12[0] + _GO_B12[1] * tma2
    return np.array([[_GO_B11[0] + _GO_B11[1] * tma1, b12], [b12, _GO_B22[0] + _GO_B22[1] * tma2]])


def _arm_vector(arm):
    missing = [k for k in _ARM_KEYS if k not in arm]
    if missing:
        raise KeyError(f"arm dict is missing keys {missing}")
    return [float(arm[k]) for k in _ARM_KEYS]


def _B_vector(B):
    Bm = np.zeros((2, 2)) if B is None else np.asarray(B, float)
    if Bm.shape != (2, 2):
        raise ValueError("B must be a 2x2 array")
    return [Bm[0, 0], Bm[0, 1], Bm[1, 0], Bm[1, 1]]


# ----------------------------------------------------------------------------
# Collocation solver
# ----------------------------------------------------------------------------
class ReferenceTC:
    """Minimum torque-change problem by Gauss-Legendre direct collocation.

    The NLP is built once; the arm, viscosity, boundary angles, duration and
    via points are NLP parameters, so :meth:`solve` can be called repeatedly.

    Parameters
    ----------
    n_intervals : int, optional
        Number of collocation intervals when ``n_via == 0``; with via points
        the horizon is split into ``n_via + 1`` segments at the via times and
        each segment gets ``ceil(n_intervals / (n_via + 1))`` intervals.
    degree : int, optional
        Number of Gauss-Legendre collocation points per interval.
    n_via : int, optional
        Number of interior via points.
    sagittal : bool, optional
        If true, gravity ``g = 9.8 m/s^2`` acts (sagittal plane); otherwise
        ``g = 0`` (horizontal plane).
    """

    def __init__(self, n_intervals=DEFAULT_N_INTERVALS, degree=DEFAULT_DEGREE, n_via=0, sagittal=False):
        if n_via < 0 or degree < 1 or n_intervals < 1:
            raise ValueError("invalid n_intervals, degree or n_via")
        self.degree = int(degree)
        self.n_via = int(n_via)
        self.sagittal = bool(sagittal)
        self.g = GRAVITY if sagittal else 0.0
        self.n_seg = self.n_via + 1
        self.n_per_seg = int(np.ceil(n_intervals / self.n_seg))
        self.n_intervals = self.n_per_seg * self.n_seg
        self._build()

    # -- construction --------------------------------------------------------
    def _build(self):
        d = self.degree
        N = self.n_intervals

        # Collocation points on [0, 1] and the Lagrange basis on [0, roots].
        roots = np.array(ca.collocation_points(d, "legendre"))
        tau_root = np.concatenate([[0.0], roots])
        self._tau_root = tau_root
        Cm, Dm = _collocation_matrices(tau_root)
        _, wg = np.polynomial.legendre.leggauss(d)
        Wq = np.concatenate([[0.0], 0.5 * wg])  # Gauss weights on [0, 1]

        # Parameters.
        p_arm = ca.SX.sym("arm", 8)
        p_B = ca.SX.sym("B", 4)
        p_ths = ca.SX.sym("th_s", 2)
        p_the = ca.SX.sym("th_e", 2)
        p_T = ca.SX.sym("T")
        p_via = ca.SX.sym("via", 2 * self.n_via)
        p_h = ca.SX.sym("h", N)  # normalised interval lengths
        p_scale = ca.SX.sym("scale")
        p = ca.vertcat(p_arm, p_B, p_ths, p_the, p_T, p_via, p_h, p_scale)

        # Integrand and dynamics in normalised time.
        x = ca.SX.sym("x", 6)  # q, q' = T th', q'' = T^2 th''
        v = ca.SX.sym("v", 2)  # q''' = T^3 th'''
        th = x[0:2]
        dth = x[2:4] / p_T
        ddth = x[4:6] / p_T**2
        dddth = v / p_T**3
        a = ca.SX.sym("a", 2)
        b = ca.SX.sym("b", 2)
        c = ca.SX.sym("c", 2)
        t1, t2 = _torque_expr(a, b, c, [p_arm[i] for i in range(8)], [p_B[i] for i in range(4)], self.g, ca.cos, ca.sin)
        tau_abc = ca.vertcat(t1, t2)
        # dtau/dt = dtau/dth th' + dtau/dth' th'' + dtau/dth'' th''' (chain rule).
        e = ca.SX.sym("e", 2)
        dtau_expr = (
            ca.mtimes(ca.jacobian(tau_abc, a), b)
            + ca.mtimes(ca.jacobian(tau_abc, b), c)
            + ca.mtimes(ca.jacobian(tau_abc, c), e)
        )
        dtau_fun = ca.Function("dtau", [a, b, c, e, p_arm, p_B], [dtau_expr])
        self._tau_fun = ca.Function("tau", [a, b, c, p_arm, p_B], [tau_abc])
        dtau_phys = dtau_fun(th, dth, ddth, dddth, p_arm, p_B)
        # Integrand per unit normalised time: 1/2 |dtau/dt|^2 * T.
        L = 0.5 * ca.sumsqr(dtau_phys) * p_T
        f = ca.vertcat(x[2:6], v)

        # Decision variables.
        Xn = [ca.SX.sym(f"X_{k}", 6) for k in range(N + 1)]
        Xc = [[ca.SX.sym(f"Xc_{k}_{j}", 6) for j in range(d)] for k in range(N)]
        Uc = [[ca.SX.sym(f"U_{k}_{j}", 2) for j in range(d)] for k in range(N)]
        w = []
        for k in range(N):
            w.append(Xn[k])
            for j in range(d):
                w.append(Xc[k][j])
                w.append(Uc[k][j])
        w.append(Xn[N])
        w = ca.vertcat(*w)
        self._nw = w.numel()

        Lfun = ca.Function("L", [x, v, p], [L])
        ffun = ca.Function("f", [x, v], [f])

        J = 0
        g = []
        for k in range(N):
            h = p_h[k]
            Xk = [Xn[k]] + Xc[k]
            # Written with increments X_r - X_0 (the rows of Cm sum to 0 and
            # Dm sums to 1) to avoid cancellation of O(1) values to O(h).
            dX = [Xk[r] - Xk[0] for r in range(1, d + 1)]
            for j in range(1, d + 1):
                xp = 0
                for r in range(1, d + 1):
                    xp = xp + Cm[r, j] * dX[r - 1]
                g.append(xp - h * ffun(Xk[j], Uc[k][j - 1]))
                J = J + Wq[j] * h * Lfun(Xk[j], Uc[k][j - 1], p)
            xend = 0
            for r in range(1, d + 1):
                xend = xend + Dm[r] * dX[r - 1]
            g.append(xend - (Xn[k + 1] - Xn[k]))
        # Boundary conditions.
        g.append(Xn[0] - ca.vertcat(p_ths, 0, 0, 0, 0))
        g.append(Xn[N] - ca.vertcat(p_the, 0, 0, 0, 0))
        for i in range(self.n_via):
            g.append(Xn[(i + 1) * self.n_per_seg][0:2] - p_via[2 * i : 2 * i + 2])
        g = ca.vertcat(*g)

        opts = {
            "ipopt.tol": 1e-13,
            "ipopt.acceptable_tol": 1e-11,
            "ipopt.constr_viol_tol": 1e-12,
            "ipopt.print_level": 0,
            "ipopt.max_iter": 500,
            "ipopt.sb": "yes",
            "print_time": False,
        }
        self._solver = ca.nlpsol("solver", "ipopt", {"x": w, "p": p, "f": J * p_scale, "g": g}, opts)
        self._cost_fun = ca.Function("cost", [w, p], [J])

        # Index maps from w to states/controls.
        stride = 6 + d * 8
        self._idx_xn = np.array([[k * stride + i for i in range(6)] for k in range(N + 1)])
        self._idx_xc = np.array([[[k * stride + 6 + j * 8 + i for i in range(6)] for j in range(d)] for k in range(N)])
        self._idx_u = np.array(
            [[[k * stride + 6 + j * 8 + 6 + i for i in range(2)] for j in range(d)] for k in range(N)]
        )

    # -- helpers -------------------------------------------------------------
    def _mesh(self, duration, via_times, grading):
        """Physical mesh nodes (N + 1,) and normalised interval lengths (N,)."""
        T = float(duration)
        bounds = np.concatenate([[0.0], np.asarray(via_times, float), [T]])
        if np.any(np.diff(bounds) <= 0):
            raise ValueError("via times must satisfy 0 < t_1 < ... < T")
        if not 0.0 <= grading <= 1.0:
            raise ValueError("grading must lie in [0, 1]")
        u = np.linspace(0.0, 1.0, self.n_per_seg + 1)
        frac = (1.0 - grading) * u + grading * 0.5 * (1.0 - np.cos(np.pi * u))
        frac[0], frac[-1] = 0.0, 1.0
        mesh = np.concatenate([bounds[i] + (bounds[i + 1] - bounds[i]) * frac[:-1] for i in range(self.n_seg)] + [[T]])
        for i in range(1, self.n_seg):
            mesh[i * self.n_per_seg] = bounds[i]
        h = np.diff(mesh) / T
        return mesh, h

    def _initial_guess(self, mesh, T, ths, the):
        """Minimum angle-jerk quintic on all nodes, in normalised units."""
        dlt = the - ths
        w0 = np.zeros(self._nw)

        def state(s):
            s = np.asarray(s)[..., None]
            q = ths + dlt * (10 * s**3 - 15 * s**4 + 6 * s**5)
            dq = dlt * (30 * s**2 - 60 * s**3 + 30 * s**4)
            ddq = dlt * (60 * s - 180 * s**2 + 120 * s**3)
            v = dlt * (60 - 360 * s + 360 * s**2)
            return np.concatenate([q, dq, ddq], axis=-1), v

        sn = mesh / T
        xs, _ = state(sn)
        w0[self._idx_xn] = xs
        sc = sn[:-1, None] + np.diff(sn)[:, None] * self._tau_root[None, 1:]
        xs, vs = state(sc)
        w0[self._idx_xc] = xs
        w0[self._idx_u] = vs
        return w0

    def _params(self, arm, B, ths, the, T, via_thetas, h, scale):
        via = np.asarray(via_thetas, float).reshape(-1)
        if via.size != 2 * self.n_via:
            raise ValueError(f"expected {self.n_via} via points")
        return np.concatenate([_arm_vector(arm), _B_vector(B), ths, the, [T], via, h, [scale]])

    # -- public API ----------------------------------------------------------
    def solve(
        self,
        arm,
        B,
        theta_start,
        theta_end,
        duration,
        via_times=(),
        via_thetas=(),
        warm_start=None,
        grading=DEFAULT_GRADING,
    ):
        """Solve the minimum torque-change problem.

        Parameters
        ----------
        arm : dict
            Arm parameters with keys ``M1 M2 L1 L2 S1 S2 I1 I2`` (SI).
        B : array_like, shape (2, 2) or None
            Viscosity matrix (N m s / rad); ``None`` means zeros.
        theta_start, theta_end : array_like, shape (2,)
            Start and end joint angles (rad).
        duration : float
            Movement time T (s).
        via_times : sequence of float, optional
            Via times ``0 < t_1 < ... < T`` (s); length ``n_via``.
        via_thetas : array_like, shape (n_via, 2), optional
            Joint angles (rad) to pass through at the via times.
        grading : float, optional
            Mesh grading in ``[0, 1]``: within each segment the interval
            boundaries are ``(1 - a) u + a (1 - cos(pi u)) / 2`` for uniform
            ``u``, so ``a = 0`` is a uniform mesh and larger ``a`` refines
            towards the segment ends, where viscosity creates boundary layers
            (of width about inertia / viscosity) in long movements.
        warm_start : dict, optional
            A previous result of this object whose solution (in normalised
            time) is used as the initial guess instead of the quintic.

        Returns
        -------
        dict
            ``cost`` (N^2 m^2 / s), ``success``, ``status``, ``iterations``,
            ``solve_time_s``, and the trajectory at all mesh and collocation
            nodes (sorted by time): ``t`` (n,), ``theta``, ``dtheta``,
            ``ddtheta`` (n, 2); ``t_colloc`` and ``dddtheta_colloc`` (the
            control at the collocation points); ``mesh`` (N + 1,),
            ``tau_root`` and ``nodal_states`` (N, d + 1, 6, physical units),
            the interpolation data used by :func:`evaluate_trajectory`;
            ``B``, ``g``, ``n_intervals`` and ``degree``.
        """
        T = float(duration)
        ths = np.asarray(theta_start, float).reshape(2)
        the = np.asarray(theta_end, float).reshape(2)
        via_times = tuple(float(t) for t in via_times)
        if len(via_times) != self.n_via:
            raise ValueError(f"expected {self.n_via} via times")
        mesh, h = self._mesh(T, via_times, grading)
        if warm_start is not None:
            w0 = np.asarray(warm_start["_w"], float)
        else:
            w0 = self._initial_guess(mesh, T, ths, the)
        p = self._params(arm, B, ths, the, T, via_thetas, h, 1.0)
        c0 = float(self._cost_fun(w0, p))
        p[-1] = 1.0 / c0 if c0 > 1e-300 else 1.0

        t0 = time.perf_counter()
        sol = self._solver(x0=w0, p=p, lbg=0, ubg=0)
        elapsed = time.perf_counter() - t0
        stats = self._solver.stats()
        wopt = np.asarray(sol["x"]).ravel()
        cost = float(self._cost_fun(wopt, p))
        return self._package(wopt, cost, stats, elapsed, mesh, T, B)

    def _package(self, wopt, cost, stats, elapsed, mesh, T, B):
        d = self.degree
        N = self.n_intervals
        scale = np.array([1, 1, 1 / T, 1 / T, 1 / T**2, 1 / T**2])
        xn = wopt[self._idx_xn] * scale  # (N + 1, 6)
        xc = wopt[self._idx_xc] * scale  # (N, d, 6)
        nodal = np.concatenate([xn[:-1, None, :], xc], axis=1)  # (N, d + 1, 6)
        tc = mesh[:-1, None] + np.diff(mesh)[:, None] * self._tau_root[None, :]
        t_all = np.concatenate([tc.reshape(-1), [mesh[-1]]])
        x_all = np.concatenate([nodal.reshape(-1, 6), xn[-1:]], axis=0)
        u = wopt[self._idx_u] / T**3
        return {
            "cost": cost,
            "success": bool(stats["success"]),
            "status": str(stats["return_status"]),
            "iterations": int(stats["iter_count"]),
            "solve_time_s": elapsed,
            "t": t_all,
            "theta": x_all[:, 0:2],
            "dtheta": x_all[:, 2:4],
            "ddtheta": x_all[:, 4:6],
            "t_colloc": tc[:, 1:].reshape(-1),
            "dddtheta_colloc": u.reshape(-1, 2),
            "mesh": mesh,
            "nodal_states": nodal,
            "B": np.zeros((2, 2)) if B is None else np.asarray(B, float).copy(),
            "g": self.g,
            "n_intervals": N,
            "degree": d,
            "tau_root": self._tau_root,
            "_w": wopt,
        }


def evaluate_trajectory(result, t):
    """Evaluate the collocation polynomial of a solution at arbitrary times.

    Parameters
    ----------
    result : dict
        A result of :meth:`ReferenceTC.solve` or :func:`reference_cost`.
    t : array_like
        Times in ``[0, T]`` (s).

    Returns
    -------
    theta, dtheta, ddtheta : ndarray, shape (len(t), 2)
        Joint angles, velocities and accelerations.
    """
    t = np.atleast_1d(np.asarray(t, float))
    mesh = result["mesh"]
    k = np.clip(np.searchsorted(mesh, t, side="right") - 1, 0, len(mesh) - 2)
    s = (t - mesh[k]) / (mesh[k + 1] - mesh[k])
    basis = _lagrange_basis(result["tau_root"], s)  # (len(t), d + 1)
    x = np.einsum("nr,nri->ni", basis, result["nodal_states"][k])
    return x[:, 0:2], x[:, 2:4], x[:, 4:6]


def mean_abs_torque(result, arm, n_gauss=20):
    """Time mean of ``|tau_i|`` over ``[0, T]``, computed with B = 0.

    The torque (gravity included if the result is from the sagittal plane) is
    evaluated on the collocation polynomial; the zero crossings of each
    ``tau_i`` are located by root finding and the pieces between them are
    integrated with ``n_gauss``-point Gauss-Legendre quadrature, so the kinks
    of ``|tau|`` do not degrade the accuracy.

    Parameters
    ----------
    result : dict
        A result of :meth:`ReferenceTC.solve` or :func:`reference_cost`.
    arm : dict
        Arm parameters.
    n_gauss : int, optional
        Gauss points per piece.

    Returns
    -------
    ndarray, shape (2,)
        ``[mean |tau_1|, mean |tau_2|]`` (N m).
    """
    g = result["g"]

    def tau_at(tt, i=None):
        th, dth, ddth = evaluate_trajectory(result, tt)
        tq = torque(arm, th, dth, ddth, None, g)
        return tq if i is None else tq[:, i]

    return _mean_abs(tau_at, result["mesh"], n_gauss)


def _collocation_matrices(nodes):
    """Differentiation and end-point matrices of the Lagrange basis on ``nodes``.

    Returns ``C`` with ``C[r, j] = L_r'(nodes[j])`` and ``D`` with
    ``D[r] = L_r(1)``.  ``C`` is formed with the barycentric formula and its
    diagonal set to minus the off-diagonal sum, so that ``sum_r C[r, j] = 0``
    holds to rounding: otherwise the rounding error, divided by the interval
    length, would produce a cost error growing like the number of intervals.
    """
    x = np.asarray(nodes, float)
    n = len(x)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    wb = 1.0 / np.prod(diff, axis=1)  # barycentric weights
    Dmat = np.zeros((n, n))  # Dmat[j, r] = L_r'(x_j)
    for j in range(n):
        for r in range(n):
            if r != j:
                Dmat[j, r] = (wb[r] / wb[j]) / (x[j] - x[r])
        Dmat[j, j] = -np.sum(Dmat[j, :])
    end = _lagrange_basis(x, np.array([1.0]))[0]
    end = end / np.sum(end)
    return Dmat.T.copy(), end


def _lagrange_basis(nodes, s):
    """Lagrange basis polynomials on ``nodes`` evaluated at ``s``: (len(s), n)."""
    s = np.asarray(s, float)[:, None]
    n = len(nodes)
    out = np.ones((s.shape[0], n))
    for r in range(n):
        for m in range(n):
            if m != r:
                out[:, r] *= (s[:, 0] - nodes[m]) / (nodes[r] - nodes[m])
    return out


def _mean_abs(tau_at, mesh, n_gauss):
    """Time mean of |tau_i| over the mesh span, splitting at zero crossings."""
    xg, wg = np.polynomial.legendre.leggauss(n_gauss)
    xg = 0.5 * (xg + 1.0)
    wg = 0.5 * wg
    T = mesh[-1] - mesh[0]
    total = np.zeros(2)
    a = mesh[:-1]
    b = mesh[1:]
    # Sample finely to detect sign changes inside each interval.
    ns = 4 * n_gauss
    ss = np.linspace(0.0, 1.0, ns + 1)
    tt = a[:, None] + (b - a)[:, None] * ss[None, :]
    vals = tau_at(tt.reshape(-1)).reshape(len(a), ns + 1, 2)
    for i in range(2):
        for k in range(len(a)):
            v = vals[k, :, i]
            pts = [a[k]]
            sgn = np.sign(v)
            for j in range(ns):
                if sgn[j] == 0.0 and j > 0:
                    pts.append(tt[k, j])
                elif sgn[j] * sgn[j + 1] < 0:
                    pts.append(
                        brentq(
                            lambda x: tau_at(np.array([x]), i)[0],
                            tt[k, j],
                            tt[k, j + 1],
                            xtol=1e-15,
                            rtol=4 * np.finfo(float).eps,
                        )
                    )
            pts.append(b[k])
            pts = np.array(pts)
            lo, hi = pts[:-1], pts[1:]
            tq = (lo[:, None] + (hi - lo)[:, None] * xg[None, :]).reshape(-1)
            fv = np.abs(tau_at(tq, i)).reshape(len(lo), n_gauss)
            total[i] += np.sum((hi - lo) * (fv @ wg))
    return total / T


# ----------------------------------------------------------------------------
# Convenience front end
# ----------------------------------------------------------------------------
_CACHE: dict = {}


def _get_problem(n_intervals, degree, n_via, sagittal):
    """Return the cached :class:`ReferenceTC` for this structure, building it once."""
    key = (int(n_intervals), int(degree), int(n_via), bool(sagittal))
    if key not in _CACHE:
        _CACHE[key] = ReferenceTC(n_intervals, degree, n_via, sagittal)
    return _CACHE[key]


def reference_cost(
    arm,
    plane,
    theta_start,
    theta_end,
    duration,
    B=None,
    viscosity="const",
    via_times=(),
    via_thetas=(),
    n_intervals=DEFAULT_N_INTERVALS,
    degree=DEFAULT_DEGREE,
    grading=DEFAULT_GRADING,
    tol_B=1e-11,
    max_iter_B=200,
):
    """Minimum torque-change cost by the CasADi/IPOPT reference solver.

    Parameters
    ----------
    arm : dict
        Arm parameters with keys ``M1 M2 L1 L2 S1 S2 I1 I2`` (SI).
    plane : {'horizontal', 'sagittal'}
        Movement plane (gravity acts only in the sagittal plane).
    theta_start, theta_end : array_like, shape (2,)
        Start and end joint angles (rad).
    duration : float
        Movement time T (s).
    B : array_like, shape (2, 2), optional
        Constant viscosity matrix (``viscosity='const'``); ``None`` = zeros.
        Ignored for ``viscosity='gomi-osu'``.
    viscosity : {'const', 'gomi-osu'}, optional
        ``'gomi-osu'`` iterates ``B = gomi_osu_B(mean |tau|)`` (mean of the
        B = 0 torque of the optimal trajectory) to a fixed point.
    via_times, via_thetas : optional
        Interior via points (positions only).
    n_intervals, degree : int, optional
        Collocation mesh (total intervals, Gauss-Legendre degree).
    grading : float, optional
        Mesh grading, see :meth:`ReferenceTC.solve`.
    tol_B : float, optional
        Stopping tolerance on ``max |B_new - B|`` for ``'gomi-osu'``.
    max_iter_B : int, optional
        Maximum number of fixed-point iterations.

    Returns
    -------
    dict
        The result of :meth:`ReferenceTC.solve` plus ``B`` (the final
        viscosity matrix), ``via_times``, and for ``'gomi-osu'`` also
        ``tma`` (mean |tau| of the final trajectory), ``B_iterations`` and
        ``B_change`` (last ``max |B_new - B|``).  ``solve_time_s`` is the
        total over all IPOPT solves.
    """
    if plane not in ("horizontal", "sagittal"):
        raise ValueError("plane must be 'horizontal' or 'sagittal'")
    via_times = tuple(float(t) for t in via_times)
    prob = _get_problem(n_intervals, degree, len(via_times), plane == "sagittal")
    if viscosity == "const":
        res = prob.solve(arm, B, theta_start, theta_end, duration, via_times, via_thetas, grading=grading)
        res["via_times"] = via_times
        return res
    if viscosity != "gomi-osu":
        raise ValueError("viscosity must be 'const' or 'gomi-osu'")

    Bc = gomi_osu_B((0.0, 0.0))
    res = None
    total_time = 0.0
    success = True
    change = np.inf
    for it in range(1, max_iter_B + 1):
        res = prob.solve(
            arm, Bc, theta_start, theta_end, duration, via_times, via_thetas, warm_start=res, grading=grading
        )
        total_time += res["solve_time_s"]
        success = success and res["success"]
        tma = mean_abs_torque(res, arm)
        Bn = gomi_osu_B(tma)
        change = float(np.max(np.abs(Bn - Bc)))
        Bc = Bn
        if change < tol_B:
            break
    # One last solve with the converged B so that the returned trajectory
    # and B are mutually consistent.
    res = prob.solve(arm, Bc, theta_start, theta_end, duration, via_times, via_thetas, warm_start=res, grading=grading)
    total_time += res["solve_time_s"]
    tma = mean_abs_torque(res, arm)
    res["tma"] = tma
    res["B_change"] = float(np.max(np.abs(gomi_osu_B(tma) - Bc)))
    res["B_iterations"] = it
    res["success"] = bool(success and res["success"] and change < tol_B)
    res["solve_time_s"] = total_time
    res["via_times"] = via_times
    return res
