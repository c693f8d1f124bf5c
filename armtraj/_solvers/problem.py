"""The torque-change problems the kernels solve, and the layout of their unknowns.

:class:`Problem`
    One movement through fixed knots (0, the via times, T) with a constant viscosity.
:class:`StackedProblems`
    Many point-to-point movements sharing the arm and plane.
:class:`Layout`
    The affine map from a problem's unknown vector (Jacobi coefficients per
    segment, then the velocities and accelerations at interior knots) to the
    joint derivatives on each segment.
:class:`SpectralSolution`
    An unknown vector with its layout, as an inner iteration left it.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass, field

import numpy as np

from armtraj._basis.jacobi import basis, hermite_basis
from armtraj._model.kinematics import GRAVITY
from armtraj._trajectory import PiecewiseTrajectory, SpectralTrajectory

__all__ = ["Problem", "StackedProblems", "Layout", "SpectralSolution", "lean_nodes", "generated_params"]


def generated_params(arm, plane: str, B) -> tuple:
    """The parameter tuple of the generated Euler–Poisson code: arm, viscosity (2, 2) and gravity.

    ``B`` (2, 2) gives scalars; the four entries of B may also be (b, 1) columns
    (one viscosity per movement of a stacked batch).
    """
    a = arm
    return (a.M1, a.M2, a.L1, a.L2, a.S1, a.S2, a.I1, a.I2, B[0][0], B[0][1], B[1][0], B[1][1], GRAVITY[plane])


@dataclass(frozen=True, eq=False)
class Problem:
    """A torque-change problem with a constant viscosity B, through fixed knots.

    Attributes
    ----------
    arm : Arm
    plane : str
    knots : ndarray (n_seg + 1,)
        Knot times (s): 0, the via times, T.
    positions : ndarray (n_seg + 1, 2)
        Joint angles (rad) at the knots.
    B : ndarray (2, 2)
        Viscosity, N·m·s/rad.
    start_state, end_state : ndarray (2, 2)
        Velocity (rad/s, row 0) and acceleration (rad/s², row 1) at t = 0 and
        at t = T; zero for a movement from rest to rest.
    """

    arm: object
    plane: str
    knots: np.ndarray
    positions: np.ndarray
    B: np.ndarray
    start_state: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    end_state: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))

    @classmethod
    def point_to_point(cls, arm, plane, T, theta_start, theta_end, B, start_state=None, end_state=None):
        return cls(
            arm,
            plane,
            np.array([0.0, float(T)]),
            np.stack([np.asarray(theta_start, float), np.asarray(theta_end, float)]),
            np.asarray(B, float),
            np.zeros((2, 2)) if start_state is None else np.asarray(start_state, float),
            np.zeros((2, 2)) if end_state is None else np.asarray(end_state, float),
        )

    def replace(self, **kw) -> "Problem":
        return dataclasses.replace(self, **kw)

    @property
    def n_seg(self) -> int:
        return len(self.knots) - 1

    @property
    def T(self) -> float:
        return float(self.knots[-1] - self.knots[0])

    @property
    def params(self) -> tuple:
        return generated_params(self.arm, self.plane, self.B)


@dataclass(frozen=True, eq=False)
class StackedProblems:
    """n point-to-point problems with a constant viscosity, sharing arm and plane.

    Attributes
    ----------
    arm : Arm
    plane : str
    T : ndarray (n,)
        Durations, s.
    theta_start, theta_end : ndarray (n, 2)
        Joint angles at t = 0 and t = T, rad.
    B : ndarray (n, 2, 2)
        Viscosities, N·m·s/rad.
    start_state, end_state : ndarray (n, 2, 2)
        Velocity (rad/s, row 0) and acceleration (rad/s², row 1) at the ends.
    """

    arm: object
    plane: str
    T: np.ndarray
    theta_start: np.ndarray
    theta_end: np.ndarray
    B: np.ndarray
    start_state: np.ndarray
    end_state: np.ndarray

    def __len__(self) -> int:
        return len(self.T)

    @classmethod
    def single(cls, arm, plane, T: float, theta_start, theta_end, B, start_state, end_state) -> "StackedProblems":
        """One point-to-point movement (duration T s; angles (2,), B, end states (2, 2)), stacked.

        The arrays of :meth:`of` of its :class:`Problem` (the same values, shapes and types, new
        arrays), without building the Problem: :func:`armtraj.solve` makes one per call.
        """
        return cls(
            arm,
            plane,
            np.array((float(T),)),
            np.array(theta_start, float, ndmin=2),
            np.array(theta_end, float, ndmin=2),
            np.array(B, float, ndmin=3),
            np.array(start_state, float, ndmin=3),
            np.array(end_state, float, ndmin=3),
        )

    @classmethod
    def of(cls, problems) -> "StackedProblems":
        """Point-to-point :class:`Problem` objects of one arm and plane, stacked."""
        p0 = problems[0]
        if len(problems) == 1:
            return cls.single(
                p0.arm, p0.plane, p0.T, p0.positions[0], p0.positions[1], p0.B, p0.start_state, p0.end_state
            )
        return cls(
            p0.arm,
            p0.plane,
            np.array([p.T for p in problems]),
            np.stack([p.positions[0] for p in problems]),
            np.stack([p.positions[1] for p in problems]),
            np.stack([np.asarray(p.B, float) for p in problems]),
            np.stack([p.start_state for p in problems]),
            np.stack([p.end_state for p in problems]),
        )

    def params(self, idx, B=None):
        """Parameters of the generated code for movements idx (with viscosities ``B`` (b, 2, 2), default
        their own); a viscosity entry shared by all rows as a number, else as a (b, 1) column."""
        B = self.B[idx] if B is None else B
        cols = [[None, None], [None, None]]
        for r, c in ((0, 0), (0, 1), (1, 0), (1, 1)):
            v = B[:, r, c]
            cols[r][c] = float(v[0]) if np.all(v == v[0]) else v[:, None]
        return generated_params(self.arm, self.plane, cols)


def lean_nodes(K: int) -> int:
    """Gauss–Legendre nodes of the cost certificate's quadrature at basis size K (per segment).

    K + 10 resolve the cost to rounding for the K it uses (measured against
    2K + 32: equal to 1e-13), though not the highest coefficients to 1e-12.
    """
    return int(K) + 10


#: Segment maps of :meth:`Layout.affine` by what they depend on, oldest first, at most
#: :data:`_AFFINE_MAX_BYTES` of them (an extraction's are a few tens of kB each).
_AFFINE: dict = {}
_AFFINE_BYTES = [0]
_AFFINE_MAX_BYTES = 64 * 2**20
_AFFINE_LOCK = threading.Lock()


class Layout:
    r"""The affine map from the unknown vector u to the joint derivatives on each segment.

    u holds, per segment, the Jacobi coefficients of joint 0 then of joint 1
    (K + 1 each), followed, per interior knot, by (θ₀', θ₁', θ₀'', θ₁'')
    (rad/s, rad/s²). On segment j at normalized times s, the n-th time
    derivative of joint i is ``c[m, 2n+i] + X[m, 2n+i, :] @ u[index(j)]``
    with ``(c, X) = affine(j, s, order)``.
    """

    def __init__(self, prob: Problem, K: int, lean: bool = False):
        self.prob = prob
        self.K = int(K)
        # Gauss-Legendre nodes per segment of the Galerkin cost: 2K + 32 resolve the
        # coefficients to rounding (the residual certificate's tail test needs that); K + 10
        # resolve the cost to rounding, which is all the cost certificate needs.
        self.lean = bool(lean)
        self.n_quad = lean_nodes(self.K) if lean else 2 * self.K + 32
        self.n_seg = prob.n_seg
        self.nc = 2 * (self.K + 1)
        self.n_coef = self.n_seg * self.nc
        self.N = self.n_coef + 4 * (self.n_seg - 1)
        self.h = np.diff(prob.knots)
        self._cache: dict = {}

    def index(self, j: int) -> np.ndarray:
        """Global indices of the unknowns that segment j depends on."""
        idx = [np.arange(j * self.nc, (j + 1) * self.nc)]
        if j > 0:
            idx.append(self.n_coef + 4 * (j - 1) + np.arange(4))
        if j < self.n_seg - 1:
            idx.append(self.n_coef + 4 * j + np.arange(4))
        return np.concatenate(idx)

    def affine(self, j: int, s: np.ndarray, order: int):
        """(c, X) of segment j at normalized times s, shapes (m, 2(order+1)) and (m, 2(order+1), n_local).

        Read-only, and shared with every layout whose segment has the same duration, end
        positions, free or given end states and basis size (:data:`_AFFINE`): an extraction
        tries layouts that differ from each other in a segment or two.
        """
        left, right = j > 0, j < self.n_seg - 1
        prob = self.prob
        key = (
            self.K,
            order,
            np.asarray(s, float).tobytes(),
            float(self.h[j]),
            left,
            right,
            prob.positions[j].tobytes(),
            prob.positions[j + 1].tobytes(),
            None if left else np.asarray(prob.start_state, float).tobytes(),
            None if right else np.asarray(prob.end_state, float).tobytes(),
        )
        made = _AFFINE.get(key)
        if made is None:
            made = self._affine(j, s, order)
            for a in made:
                a.setflags(write=False)
            with _AFFINE_LOCK:  # solves may run on threads (solve_many)
                _AFFINE[key] = made
                _AFFINE_BYTES[0] += made[0].nbytes + made[1].nbytes
                while _AFFINE_BYTES[0] > _AFFINE_MAX_BYTES and len(_AFFINE) > 1:
                    old = _AFFINE.pop(next(iter(_AFFINE)))  # the oldest entry
                    _AFFINE_BYTES[0] -= old[0].nbytes + old[1].nbytes
        return made

    def _affine(self, j: int, s: np.ndarray, order: int):
        prob, K, h = self.prob, self.K, self.h[j]
        n_ord = order + 1
        Q = basis(s, K, order)  # (n_ord, m, K+1)
        Hb = hermite_basis(s, order)  # (n_ord, m, 6)
        m = len(s)
        left, right = j > 0, j < self.n_seg - 1
        X = np.zeros((m, n_ord, 2, self.nc + 4 * left + 4 * right))
        c = np.zeros((m, n_ord, 2))
        hp = h ** -np.arange(n_ord)  # h^-n
        for i in range(2):
            X[:, :, i, i * (K + 1) : (i + 1) * (K + 1)] = np.moveaxis(Q * hp[:, None, None], 0, 1)
        col = self.nc
        for (iv, ia), free, fixed in (((1, 2), left, prob.start_state), ((4, 5), right, prob.end_state)):
            v_part = (Hb[:, :, iv] * (hp * h)[:, None]).T  # h^(1-n) H^(n), (m, n_ord)
            a_part = (Hb[:, :, ia] * (hp * h * h)[:, None]).T  # h^(2-n) H^(n)
            if free:
                for i in range(2):
                    X[:, :, i, col + i] = v_part
                    X[:, :, i, col + 2 + i] = a_part
                col += 4
            else:  # an end of the movement: its velocity and acceleration are given
                c += v_part[:, :, None] * fixed[0] + a_part[:, :, None] * fixed[1]
        c += (Hb[:, :, 0] * hp[:, None]).T[:, :, None] * prob.positions[j] + (Hb[:, :, 3] * hp[:, None]).T[
            :, :, None
        ] * prob.positions[j + 1]
        return c.reshape(m, 2 * n_ord), X.reshape(m, 2 * n_ord, -1)

    def band_order(self):
        """(permutation, bandwidth): unknowns ordered knot 1, coefficients 1, knot 2, ... per segment."""
        perm = []
        for j in range(self.n_seg):
            if j > 0:
                perm.append(self.n_coef + 4 * (j - 1) + np.arange(4))
            perm.append(np.arange(j * self.nc, (j + 1) * self.nc))
        return np.concatenate(perm), self.nc + 7

    def cached_affine(self, j: int, key, s: np.ndarray, order: int):
        k = (j, key, order)
        if k not in self._cache:
            self._cache[k] = self.affine(j, s, order)
        return self._cache[k]

    def unpack(self, u):
        """(coeffs (n_seg, K+1, 2), knot states (n_seg+1, 3, 2)) from u."""
        coeffs = u[: self.n_coef].reshape(self.n_seg, 2, self.K + 1).transpose(0, 2, 1)
        states = np.zeros((self.n_seg + 1, 3, 2))
        states[:, 0] = self.prob.positions
        states[0, 1:] = self.prob.start_state
        states[-1, 1:] = self.prob.end_state
        if self.n_seg > 1:
            states[1:-1, 1:] = u[self.n_coef :].reshape(self.n_seg - 1, 2, 2)
        return coeffs, states

    def pack(self, coeffs=None, states=None) -> np.ndarray:
        """u from coefficients (n_seg, K0+1, 2), truncated or zero-padded to K + 1, and knot states."""
        u = np.zeros(self.N)
        if coeffs is not None and np.size(coeffs):
            c = np.zeros((self.n_seg, self.K + 1, 2))
            n = min(self.K + 1, coeffs.shape[1])
            c[:, :n] = coeffs[:, :n]
            u[: self.n_coef] = c.transpose(0, 2, 1).ravel()
        if states is not None and self.n_seg > 1:
            u[self.n_coef :] = np.asarray(states)[1:-1, 1:].ravel()
        return u

    def repack(self, other: "Layout", u) -> np.ndarray:
        """u of another layout (other K, same knots) carried over to this one."""
        coeffs, states = other.unpack(u)
        return self.pack(coeffs, states)

    def trajectory(self, u, viscosity=None):
        """The :class:`PiecewiseTrajectory` (or, for one segment, SpectralTrajectory) of u."""
        coeffs, states = self.unpack(u)
        p = self.prob
        if self.n_seg == 1:
            return SpectralTrajectory(
                p.arm, p.plane, p.T, p.positions[0], p.positions[1], coeffs[0], viscosity, p.start_state, p.end_state
            )
        return PiecewiseTrajectory(p.arm, p.plane, p.knots, states, coeffs, viscosity)


@dataclass
class SpectralSolution:
    u: np.ndarray
    layout: Layout
    iterations: int
    converged: bool  # the inner iteration met its tolerance
    message: str
    history: list = field(default_factory=list)  # cost (galerkin) or |E|max at the collocation points

    @property
    def K(self) -> int:
        return self.layout.K

    @property
    def coeffs(self) -> np.ndarray:
        """Jacobi coefficients: (K+1, 2) for one segment, else (n_seg, K+1, 2)."""
        c = self.layout.unpack(self.u)[0]
        return c[0] if self.layout.n_seg == 1 else c
