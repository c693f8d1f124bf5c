"""The collocation methods (armtraj._solvers.kernels.collocation): the residual certificate's polish."""

from __future__ import annotations

import numpy as np

import armtraj
from armtraj._solvers.kernels import collocation


def _polished_via_solve():
    # two segments at K = 40: the scaled Jacobian's condition number is about 1e6 here
    r = armtraj.solve_via(
        "tc",
        (-0.15, 0.35),
        (0.20, 0.40),
        0.77,
        [(0.05, 0.48)],
        via_times=[0.25],
        options=armtraj.SolverOptions(certificate="residual"),
    )
    assert r.basis_size == 40
    return r, r.trajectory.derivatives(np.linspace(0.0, 0.77, 21), 2)


def test_the_refined_normal_equations_step_as_a_qr_of_the_stacked_jacobian_would(monkeypatch):
    """Gauss–Newton steps from the normal equations alone were accurate to 1e-6-1e-4 (they square the
    condition number), so the polish stopped on rounding: 12 or 14 iterations by the CPU's BLAS
    kernels, 2.5e-9 apart. Refined, they give the polish of the QR solve (LAPACK gelsy) of the
    stacked Jacobian, the fallback, which squares nothing."""
    refined, x = _polished_via_solve()
    monkeypatch.setattr(collocation, "spd_solve_banded", lambda *args, **kwargs: None)
    qr, y = _polished_via_solve()
    assert refined.iterations == qr.iterations
    assert np.max(np.abs(x - y)) <= 1e-11 * np.max(np.abs(y))
    assert abs(refined.ep_residual_rel - qr.ep_residual_rel) <= 1e-4 * qr.ep_residual_rel
