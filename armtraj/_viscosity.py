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
from numpy.polynomial.legendre import leggauss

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


_XG, _WG = leggauss(48)


def mean_abs_torque(traj, n_grid: int = 512) -> np.ndarray:
    r"""Time mean of :math:`|\tau_i|` (N·m) of the link torque (B = 0) of a trajectory.

    :math:`|\tau_i|` has kinks where :math:`\tau_i` changes sign, which would
    limit a plain quadrature to low order; the sign changes are located on a
    grid, refined by bisection-secant steps, and each smooth piece between
    them is integrated by 48-point Gauss–Legendre quadrature.
    """
    T = traj.duration
    edges = np.unique(np.concatenate([np.linspace(0.0, T, n_grid + 1), np.asarray(traj.breakpoints)]))
    out = np.empty(2)
    zero = np.zeros((2, 2))
    tau_all = traj.torque(edges, B=zero)
    for i in range(2):
        f = tau_all[:, i]
        idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0]
        roots = []
        if idx.size:
            lo, hi = edges[idx].copy(), edges[idx + 1].copy()
            flo, fhi = f[idx].copy(), f[idx + 1].copy()
            for _ in range(60):  # regula falsi (Illinois) with a bisection guard, vectorised
                mid = np.where(np.abs(fhi - flo) > 0, lo - flo * (hi - lo) / (fhi - flo), 0.5 * (lo + hi))
                mid = np.where((mid <= lo) | (mid >= hi), 0.5 * (lo + hi), mid)
                fm = traj.torque(mid, B=zero)[:, i]
                left = np.sign(fm) == np.sign(flo)
                lo, flo = np.where(left, mid, lo), np.where(left, fm, flo)
                hi, fhi = np.where(left, hi, mid), np.where(left, fhi, fm)
                if np.max(hi - lo) < 1e-15 * T:
                    break
            roots = list(0.5 * (lo + hi))
        cuts = np.unique(np.concatenate([[0.0, T], roots, np.asarray(traj.breakpoints)]))
        a, b = cuts[:-1], cuts[1:]
        tq = (0.5 * (b - a))[:, None] * _XG[None, :] + (0.5 * (a + b))[:, None]
        wq = (0.5 * (b - a))[:, None] * _WG[None, :]
        vals = np.abs(traj.torque(tq.ravel(), B=zero)[:, i]).reshape(tq.shape)
        out[i] = np.sum(vals * wq) / T
    return out
