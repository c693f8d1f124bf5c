r"""Viscosity choices for the torque-change criteria (CONVENTIONS.md).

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

import numpy as np

from ._errors import InputError

__all__ = ["resolve_viscosity", "gomi_osu", "mean_abs_torque"]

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
        raise InputError(f"viscosity: unknown choice {spec!r}; expected gomi-osu, table, none, "
                         "or a 2x2 matrix B11,B12,B21,B22 (N·m·s/rad)")
    try:
        B = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"viscosity: expected gomi-osu, table, none or a 2x2 matrix, got {spec!r}") from None
    if B.shape == (4,):
        B = B.reshape(2, 2)
    if B.shape != (2, 2) or not np.all(np.isfinite(B)):
        raise InputError(f"viscosity: expected a finite 2x2 matrix (N·m·s/rad), got {np.asarray(spec).tolist()}")
    return "constant", B


def gomi_osu(tau_ma) -> np.ndarray:
    """Viscosity matrix (N·m·s/rad) of Eq. (9) from the mean absolute torques (N·m)."""
    t1, t2 = float(tau_ma[0]), float(tau_ma[1])
    b12 = 0.175 + 0.0375 * t2
    return np.array([[0.63 + 0.095 * t1, b12], [b12, 0.76 + 0.185 * t2]])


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


_XL, _WL = _lobatto(_NODES)
_VANDER_INV = np.linalg.inv(np.polynomial.legendre.legvander(_XL, _NODES - 1))


def mean_abs_torque(traj) -> np.ndarray:
    r"""Time mean of :math:`|\tau_i|` (N·m) of the link torque (B = 0) of a trajectory.

    :math:`|\tau_i|` has kinks where :math:`\tau_i` changes sign, which
    would limit a plain quadrature to low order. The torque is sampled at
    Gauss–Lobatto nodes of 64 panels per smooth piece; panels without a sign
    change use the Lobatto rule on :math:`|\tau_i|`; on a panel with a sign
    change the degree-11 interpolant is split at its roots and integrated
    exactly piece by piece. Accurate to about 1e-12 relative for the smooth
    torques of planned movements.
    """
    from numpy.polynomial import legendre as L

    bp = np.asarray(traj.breakpoints, dtype=float)
    edges = np.concatenate([np.linspace(a, b, _PANELS + 1)[:-1] for a, b in zip(bp[:-1], bp[1:])] + [bp[-1:]])
    a, b = edges[:-1, None], edges[1:, None]
    half = 0.5 * (b - a)
    t = (half * _XL + 0.5 * (a + b)).ravel()
    tau = traj.torque(t, B=np.zeros((2, 2))).reshape(len(edges) - 1, _NODES, 2)
    out = np.empty(2)
    for i in range(2):
        f = tau[:, :, i]
        total = np.sum(np.abs(f) * _WL * half)
        for k in np.nonzero(np.any(f > 0, axis=1) & np.any(f < 0, axis=1))[0]:
            c = _VANDER_INV @ f[k]
            r = L.legroots(c)
            r = np.sort(r.real[(np.abs(r.imag) < 1e-9) & (np.abs(r.real) < 1.0)])
            cuts = np.concatenate([[-1.0], r, [1.0]])
            ci = L.legint(c)
            exact = np.sum(np.abs(np.diff(L.legval(cuts, ci))))
            total += (exact - np.sum(np.abs(f[k]) * _WL)) * half[k, 0]
        out[i] = total / traj.duration
    return out
