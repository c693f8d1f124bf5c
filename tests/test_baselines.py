"""The papers' comparison methods (armtraj.baselines) against armtraj.solve / solve_via.

Where a baseline converges, its cost must never be below ours beyond 1e-6 relative (that would
mean our solver is wrong) and must be close to ours: Newton-like within 1e-6, steepest descent
above ours and within 1 % (measured ~1e-6 to 1e-5), FIRM within its discretization floor.
"""

from __future__ import annotations

import numpy as np
import pytest

import armtraj
from armtraj.baselines import BaselineResult, euler_poisson_along, firm, newton_like, steepest_descent

ARM = armtraj.Arm()
TABLE = ARM.B
ZERO = np.zeros((2, 2))
REL = 1e-6

# short movements, one per plane (rad, s)
CASES = {
    "horizontal": (np.radians([20.0, 100.0]), np.radians([80.0, 40.0]), 0.5),
    "sagittal": (np.radians([10.0, 90.0]), np.radians([60.0, 60.0]), 0.8),
}


def ours(plane, B, crit="ctc"):
    ths, thf, T = CASES[plane]
    # the residual certificate: these tests compare pointwise Euler-Poisson residuals (Fig. 4)
    return armtraj.solve(
        crit,
        start_angles=ths,
        end_angles=thf,
        duration=T,
        plane=plane,
        viscosity=None if crit == "tc" else B,
        options=armtraj.SolverOptions(certificate="residual"),
    )


@pytest.fixture(scope="module")
def reference():
    return {
        (plane, name): ours(plane, B, crit)
        for plane in CASES
        for name, crit, B in (("tc", "tc", ZERO), ("table", "ctc", TABLE))
    }


# --------------------------------------------------------------------------------------------
# Newton-like


@pytest.mark.parametrize("plane", list(CASES))
@pytest.mark.parametrize("name,B", [("tc", ZERO), ("table", TABLE)])
def test_newton_like_matches_ours(reference, plane, name, B):
    ths, thf, T = CASES[plane]
    r = newton_like(ARM, plane, ths, thf, T, B)
    ref = reference[(plane, name)]
    assert isinstance(r, BaselineResult) and r.method == "newton-like"
    assert r.converged and r.status == "converged", r.message
    assert r.info["bvp_status"] == 0
    assert r.cost >= ref.cost * (1 - REL)
    assert abs(r.cost - ref.cost) <= 1e-6 * ref.cost
    assert r.boundary_error < 1e-8
    assert r.theta.shape == (r.t.size, 2)
    assert r.history and r.history[-1] <= 1e-5
    # E along the movement (Fig. 4): small for Newton, smaller still for ours
    E = r.ep_values(np.linspace(0, T, 201))
    assert E.shape == (201, 2) and np.all(np.isfinite(E))
    assert r.ep_residual_rel < 1e-4
    E_ours, _ = euler_poisson_along(ref.trajectory, np.linspace(0, T, 201), ref.viscosity)
    assert np.max(np.abs(E_ours)) < np.max(np.abs(E))


def test_newton_like_reports_divergence():
    # ten times Table 1's viscosity, a long movement: Newton's residual grows (80 -> 281 -> ...) and
    # the mesh is refined past max_nodes; our solver converges on the same problem
    ths, thf, T, B = np.radians([-20.4, 45.9]), np.radians([38.5, 113.6]), 1.831, 10 * TABLE
    r = newton_like(ARM, "horizontal", ths, thf, T, B, max_nodes=1000)
    assert not r.converged
    assert r.status == "max-nodes" and r.info["bvp_status"] == 1
    assert "solve_bvp" in r.message
    ref = armtraj.solve("ctc", start_angles=ths, end_angles=thf, duration=T, plane="horizontal", viscosity=B)
    assert ref.converged
    d = r.to_dict()
    assert d["converged"] is False and d["status"] == "max-nodes"


# --------------------------------------------------------------------------------------------
# steepest descent with penalty


@pytest.mark.parametrize("plane", list(CASES))
def test_steepest_descent_slightly_above_ours(reference, plane):
    ths, thf, T = CASES[plane]
    r = steepest_descent(ARM, plane, ths, thf, T, TABLE, tol=1e-6)
    ref = reference[(plane, "table")]
    assert r.converged, r.message
    assert r.boundary_error < 1e-10  # the projection makes it admissible
    assert r.cost >= ref.cost * (1 - REL)
    assert r.cost <= ref.cost * 1.01
    assert r.cost > ref.cost  # quasi-optimal, as in Table 2
    assert np.nanmin(r.history) < 1e-6
    assert all(b <= a * (1 + 1e-12) for a, b in zip(r.cost_history, r.cost_history[1:]))  # descent


def test_steepest_descent_plain_l2_metric_is_slow():
    ths, thf, T = CASES["sagittal"]
    r = steepest_descent(ARM, "sagittal", ths, thf, T, TABLE, metric="l2", max_iter=300)
    assert not r.converged and r.status == "max-iter"
    assert r.cost >= ours("sagittal", TABLE).cost * (1 - REL)


# --------------------------------------------------------------------------------------------
# FIRM


@pytest.mark.parametrize("plane", list(CASES))
def test_firm_point_to_point(reference, plane):
    ths, thf, T = CASES[plane]
    r = firm(ARM, plane, ths, thf, T, TABLE, n_grid=40, iterations=20)
    ref = reference[(plane, "table")]
    assert r.converged, r.message
    assert r.boundary_error < 1e-8
    gaps = (np.array(r.cost_history) - ref.cost) / ref.cost
    assert np.all(gaps >= -REL)
    assert gaps[-1] < 0.01 and gaps[-1] < gaps[0] / 5


def test_firm_via_points_approaches_the_via_optimum():
    plane, T = "horizontal", 0.6
    ths, thf = np.radians([20.0, 100.0]), np.radians([80.0, 40.0])
    vt, vth = [0.3], np.radians([[60.0, 90.0]])
    ref = armtraj.solve_via(
        "ctc", start_angles=ths, end_angles=thf, duration=T, via_angles=vth, via_times=vt, plane=plane, viscosity=TABLE
    )
    r = firm(ARM, plane, ths, thf, T, TABLE, via_times=vt, via_thetas=vth, n_grid=40, iterations=20)
    assert r.converged, r.message
    assert r.via_error < 1e-9 and r.boundary_error < 1e-8
    gaps = (np.array(r.cost_history) - ref.cost) / ref.cost
    assert np.all(gaps >= -REL)  # admissible trajectories: never below the optimum
    assert np.all(np.diff(gaps) <= 1e-9)  # the gap shrinks cycle after cycle
    assert gaps[-1] < gaps[0] / 10 and gaps[-1] < 0.02
    # a finer torque grid lowers the floor (O(h^2))
    r2 = firm(ARM, plane, ths, thf, T, TABLE, via_times=vt, via_thetas=vth, n_grid=80, iterations=20)
    assert ref.cost * (1 - REL) <= r2.cost < r.cost


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_firm_sensitivities_are_the_derivatives_of_the_forward_dynamics(plane):
    """The FDM's variational equations (armtraj.baselines.firm._FDM.run) against central differences
    of the RK4 trajectory itself, in every nodal torque of both joints, viscosity and gravity on."""
    from armtraj.baselines.firm import _FDM

    ths, _, T = CASES[plane]
    nodes = np.linspace(0.0, T, 9)
    rng = np.random.default_rng(3)
    tau = rng.normal(0.0, 2.0, (len(nodes), 2))
    fdm = _FDM(ARM, plane, TABLE, nodes, ths, substeps=2)
    _, S = fdm.run(tau, sens=True)  # (N+1, 4, N+1, 2)
    h = 1e-5
    worst = 0.0
    for k in range(len(nodes)):
        for j in range(2):
            d = np.zeros_like(tau)
            d[k, j] = h
            fd = (fdm.run(tau + d, sens=False)[0] - fdm.run(tau - d, sens=False)[0]) / (2 * h)
            worst = max(worst, float(np.max(np.abs(fd - S[:, :, k, j]))))
    assert worst <= 1e-7 * float(np.max(np.abs(S)))
    assert np.max(np.abs(S)) > 1e-3  # the derivatives are not all zero


def test_firm_rejects_bad_via_times():
    ths, thf, T = CASES["horizontal"]
    with pytest.raises(armtraj.InputError):
        firm(ARM, "horizontal", ths, thf, T, TABLE, via_times=[0.6], via_thetas=np.radians([[50.0, 70.0]]))


def test_steepest_descents_jerk_integrals_and_their_transpose_are_the_dense_maps():
    """The compiled running sums of the piecewise-linear jerk give θ..θ''' at the quadrature points as
    the dense truncated-power maps do, and their adjoint is those maps' transpose (to rounding)."""
    from armtraj._basis.jacobi import gauss_legendre
    from armtraj.baselines._common import gauss_pieces
    from armtraj.baselines.steepest import _jerk_maps, _jerk_states, _jerk_states_adjoint, _local_maps

    T, N = 0.7, 50
    nodes, h = np.linspace(0.0, T, N + 1), T / N
    tq, _ = gauss_pieces(nodes, 4)
    dense = _jerk_maps(nodes, tq)  # jerk, θ'', θ', θ per unit nodal jerk
    x, _ = gauss_legendre(4)
    C = _local_maps(h, h / 2 * (x + 1))
    rng = np.random.default_rng(11)
    u, ths = rng.normal(size=(N + 1, 2)) * 100, np.array([0.3, 1.2])
    q = np.empty((4, 2, 1, len(tq)))
    _jerk_states(u, h, C, ths, q)
    for n in range(4):
        want = (dense[3 - n] @ u).T + (ths[:, None] if n == 0 else 0.0)
        np.testing.assert_allclose(q[n, :, 0], want, rtol=0, atol=1e-12 * np.abs(want).max())
    dx = rng.normal(size=(8, len(tq)))
    want = sum(dense[3 - n].T @ dx[2 * n : 2 * n + 2].T for n in range(4))
    np.testing.assert_allclose(_jerk_states_adjoint(dx, h, C), want, rtol=0, atol=1e-12 * np.abs(want).max())
