r"""Viscosity choices for the torque-change criteria (docs/conventions.md).

* ``"gomi-osu"`` (the default of the commanded-torque-change criterion):
  Eq. (9) of Wada et al. 2001,

  .. math::
      B_{11} = 0.63 + 0.095\,\tau_1^{ma},\quad B_{12} = B_{21} = 0.175 + 0.0375\,\tau_2^{ma},\quad
      B_{22} = 0.76 + 0.185\,\tau_2^{ma}\quad [\mathrm{N\,m\,s/rad}],

  with :math:`\tau_i^{ma}` the time mean of :math:`|\tau_i(t)|` of the link torque
  (Eq. 7 with B = 0, gravity included in the sagittal plane). B depends on
  the trajectory, so solvers iterate to a fixed point.
* ``"table"``: the arm's constant matrix (Table 1 of the 2004 paper by default).
* ``"none"``: B = 0 (the literal torque-change criterion).
* a 2×2 array: a constant B of the user's choice.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from armtraj._errors import InputError

__all__ = ["resolve_viscosity", "gomi_osu", "mean_abs_torque", "panel_count", "panel_times"]

CHOICES = ("gomi-osu", "table", "none")


def resolve_viscosity(spec, arm):
    """Return ``("gomi-osu", None)`` or ``("constant", B)`` with B a (2, 2) array."""
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in ("gomi-osu", "gomi_osu", "gomiosu"):
            return "gomi-osu", None
        if key == "table":
            return "constant", arm.B
        if key in ("none", "zero", "0"):
            return "constant", np.zeros((2, 2))
        raise InputError(
            f"viscosity: unknown choice {spec!r}; expected gomi-osu, table, none, "
            "or a 2x2 matrix B11,B12,B21,B22 (N·m·s/rad)"
        )
    if np.iscomplexobj(spec):  # np.asarray(..., float) would drop the imaginary part silently
        raise InputError(f"viscosity: expected a real 2x2 matrix (N·m·s/rad), got {np.asarray(spec).tolist()}")
    try:
        B = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"viscosity: expected gomi-osu, table, none or a 2x2 matrix, got {spec!r}") from None
    if B.shape == (4,):
        B = B.reshape(2, 2)
    if B.shape != (2, 2):
        raise InputError(f"viscosity: expected a finite 2x2 matrix (N·m·s/rad), got {np.asarray(spec).tolist()}")
    # the checks in Python floats: NumPy's reductions and eigvalsh on four numbers took 50 µs, which
    # every solve paid
    b11, b12, b21, b22 = B.ravel().tolist()
    if not all(map(math.isfinite, (b11, b12, b21, b22))):
        raise InputError(f"viscosity: expected a finite 2x2 matrix (N·m·s/rad), got {np.asarray(spec).tolist()}")
    # a viscosity dissipates: the symmetric part of B must be positive semi-definite (B = 0 is allowed).
    # Its smaller eigenvalue in closed form, (trace - sqrt(difference² + 4 off-diagonal²)) / 2, is
    # accurate to a few ulps of max |B|, far inside the tolerance
    low = 0.5 * (b11 + b22) - math.hypot(0.5 * (b11 - b22), 0.5 * (b12 + b21))
    if low < -1e-12 * max(abs(b11), abs(b12), abs(b21), abs(b22), 1.0):
        raise InputError(
            f"viscosity: B must dissipate energy (its symmetric part positive semi-definite); "
            f"got {B.tolist()} N·m·s/rad, whose symmetric part has the eigenvalue {low:.6g}"
        )
    return "constant", B


#: Eq. (9): (intercept N·m·s/rad, slope s/rad) of B11 (on τ1), B12 = B21 and B22 (on τ2).
GOMI_OSU = ((0.63, 0.095), (0.175, 0.0375), (0.76, 0.185))


def gomi_osu(tau_ma) -> np.ndarray:
    """Viscosity matrix (N·m·s/rad) of Eq. (9) from the mean absolute torques (N·m).

    ``tau_ma`` (2,) gives (2, 2); (n, 2) gives (n, 2, 2), one matrix per row.
    """
    t = np.asarray(tau_ma, dtype=float)
    t1, t2 = t[..., 0], t[..., 1]
    (b11, s11), (b12, s12), (b22, s22) = GOMI_OSU
    out = np.empty(t.shape[:-1] + (2, 2))
    out[..., 0, 0] = b11 + s11 * t1
    out[..., 0, 1] = out[..., 1, 0] = b12 + s12 * t2
    out[..., 1, 1] = b22 + s22 * t2
    return out


def tau_of(B) -> np.ndarray:
    """The mean absolute torques (N·m) whose Eq. (9) viscosity is B (the inverse of :func:`gomi_osu`)."""
    B = np.asarray(B, dtype=float)
    (b11, s11), _, (b22, s22) = GOMI_OSU
    return np.stack([(B[..., 0, 0] - b11) / s11, (B[..., 1, 1] - b22) / s22], -1)


#: Lobatto panels per smooth piece where the joint angles' polynomial degree is not known (a
#: hand-space spline's angles are not polynomials); see :func:`panel_count`.
_PANELS = 64
_NODES = 12


def _lobatto(n):
    """Gauss–Lobatto nodes and weights on [-1, 1] (ends included)."""
    from numpy.polynomial import legendre as L

    c = np.zeros(n)
    c[-1] = 1.0
    x = np.concatenate([[-1.0], np.sort(L.legroots(L.legder(c))), [1.0]])
    w = 2.0 / (n * (n - 1) * L.legval(x, c) ** 2)
    return x, w


def _tables():
    from numpy.polynomial import legendre as L

    x, w = _lobatto(_NODES)
    vinv = np.linalg.inv(L.legvander(x, _NODES - 1))

    def padded(c, n):
        out = np.zeros(n)
        out[: len(c)] = c
        return out

    unit = np.eye(_NODES)
    integ = np.stack([padded(L.legint(unit[k]), _NODES + 1) for k in range(_NODES)], 1)  # (N + 1, N)
    return x, w, vinv, integ


_XL, _WL, _VANDER_INV, _INTEG = _tables()


@numba.njit(cache=True, nogil=True)
def _legendre_and_derivative(c, x):
    """Value and derivative at x of the Legendre series c (N,), by the three-term recurrence."""
    p_prev, p = 1.0, x
    d_prev, d = 0.0, 1.0
    val = c[0] + c[1] * x
    der = c[1]
    for k in range(1, c.shape[0] - 1):
        p_next = ((2 * k + 1) * x * p - k * p_prev) / (k + 1)
        d_next = d_prev + (2 * k + 1) * p
        val += c[k + 1] * p_next
        der += c[k + 1] * d_next
        p_prev, p, d_prev, d = p, p_next, d, d_next
    return val, der


@numba.njit(cache=True, nogil=True)
def _root(c, lo, hi, f_lo, f_hi):
    """The root of the Legendre series c in [lo, hi], where its node values f_lo, f_hi differ in sign.

    Safeguarded Newton from the secant point: a step that leaves the bracket is
    replaced by bisection; stops when the step or the bracket is at rounding level.
    """
    x = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    s_lo = f_lo > 0
    for _ in range(60):
        v, dv = _legendre_and_derivative(c, x)
        if v == 0.0:
            return x
        if (v > 0) == s_lo:
            lo = x
        else:
            hi = x
        xn = x - v / dv if dv != 0.0 else 0.5 * (lo + hi)
        if not (lo <= xn <= hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 or hi - lo <= 1e-15:
            return xn
        x = xn
    return x


@numba.njit(cache=True, nogil=True)
def _abs_integrals(f, half, xl, wl, vinv, integ, total):
    R, P, N = f.shape
    c = np.empty(N)
    ci = np.empty(N + 1)
    cuts = np.empty(N + 1)
    for r in range(R):
        acc = 0.0
        for p in range(P):
            lob = 0.0
            pos = False
            neg = False
            for j in range(N):
                v = f[r, p, j]
                lob += abs(v) * wl[j]
                pos |= v > 0
                neg |= v < 0
            if not (pos and neg):
                acc += lob * half[r, p]
                continue
            # a sign change: split the degree N-1 interpolant at its roots and integrate each
            # piece exactly with its antiderivative
            for a in range(N):
                t = 0.0
                for j in range(N):
                    t += vinv[a, j] * f[r, p, j]
                c[a] = t
            for a in range(N + 1):
                t = 0.0
                for j in range(N):
                    t += integ[a, j] * c[j]
                ci[a] = t
            n_cut = 1
            cuts[0] = -1.0
            for j in range(N - 1):
                f0, f1 = f[r, p, j], f[r, p, j + 1]
                if (f0 > 0 and f1 < 0) or (f0 < 0 and f1 > 0):
                    cuts[n_cut] = _root(c, xl[j], xl[j + 1], f0, f1)
                    n_cut += 1
            cuts[n_cut] = 1.0
            n_cut += 1
            exact = 0.0
            prev = _legendre_and_derivative(ci, cuts[0])[0]
            for k in range(1, n_cut):
                val = _legendre_and_derivative(ci, cuts[k])[0]
                exact += abs(val - prev)
                prev = val
            acc += exact * half[r, p]
        total[r] = acc


def abs_integrals(f, half) -> np.ndarray:
    r"""Integrals of :math:`|f|` from samples of a smooth f at the Gauss–Lobatto nodes of panels.

    ``f`` (R, P, 12): each of R functions sampled on P panels; ``half`` (R, P):
    half the panel widths. A panel without a sign change uses the Lobatto rule
    on :math:`|f|`; on one with a sign change the degree-11 interpolant is split
    at its roots (one between each pair of neighbouring nodes of opposite sign,
    by safeguarded Newton) and integrated exactly piece by piece. Returns (R,).
    Compiled (one loop over the functions and panels).
    """
    # contiguous and writable whatever the caller passes (a read-only array is another Numba type,
    # which would compile a second specialization in the middle of a solve)
    f = np.require(f, dtype=float, requirements=["C", "W"])
    half = np.require(np.broadcast_to(half, f.shape[:2]), dtype=float, requirements=["C", "W"])
    total = np.empty(f.shape[0])
    _abs_integrals(f, half, _XL, _WL, _VANDER_INV, _INTEG, total)
    return total


def panel_count(K: int | None = None) -> int:
    r"""Lobatto panels per smooth piece for the mean :math:`|\tau|` of joint angles of basis size K.

    The angles of a piece are polynomials of degree K + 5 (the quintic Hermite part and K + 1
    Jacobi terms), so their torques need finer panels as K grows: K + 16 panels, at least 16,
    of 12 nodes each. Against 1,024 panels, on 150 certified movements of 0.15-6 s (K = 16-80;
    benchmarks/mean_torque_panels.py), this rule is never more than 8e-16 relative further off
    than the 64 panels used before for every K, and closer at K > 48, where 64 were not enough
    (7e-13 at K = 64). K None (the degree is not known, e.g. a hand-space spline's angles): 64.
    """
    return _PANELS if K is None else max(16, int(K) + 16)


def panel_times(breakpoints, panels: int = _PANELS):
    """Times (s) of the Lobatto nodes of ``panels`` equal panels per smooth piece, (P, 12), and half widths (P,)."""
    bp = np.asarray(breakpoints, dtype=float)
    edges = np.concatenate([np.linspace(a, b, panels + 1)[:-1] for a, b in zip(bp[:-1], bp[1:])] + [bp[-1:]])
    a, b = edges[:-1, None], edges[1:, None]
    half = 0.5 * (b - a)
    return half * _XL + 0.5 * (a + b), half[:, 0]


def mean_abs_torque(traj) -> np.ndarray:
    r"""Time mean of :math:`|\tau_i|` (N·m) of the link torque (B = 0) of a trajectory.

    :math:`|\tau_i|` has kinks where :math:`\tau_i` changes sign, which
    would limit a plain quadrature to low order. The torque is sampled at
    Gauss–Lobatto nodes of equal panels per smooth piece (:func:`panel_count`
    of the pieces' basis size: K + 16, at least 16; 64 where the angles are not
    polynomials) and integrated by :func:`abs_integrals` (exact across sign
    changes). Accurate to about 1e-13 relative for the smooth torques of planned
    movements; a torque that only touches zero between two nodes (near a rest
    end in the horizontal plane, at the level of 1e-9 of its peak) is missed
    there, an error of that order.
    """
    coeffs = getattr(traj, "segment_coeffs", None)
    K = None if coeffs is None else max(coeffs.shape[1] - 1, 0)
    t, half = panel_times(traj.breakpoints, panel_count(K))
    tau = traj.torque(t.ravel(), B=np.zeros((2, 2))).reshape(t.shape + (2,))
    f = np.moveaxis(tau, -1, 0)  # (2, P, N)
    return abs_integrals(f, np.broadcast_to(half, f.shape[:2])) / traj.duration
