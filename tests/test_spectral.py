"""The Euler–Poisson spectral solver for torque change and commanded torque change."""

import numpy as np
import pytest

import armtraj
from armtraj import ConvergenceError, InputError, SolverOptions
from armtraj._solvers.core import solve_fixed_B
from armtraj._solvers.kernels.collocation import ep_residual
from armtraj._solvers.problem import Problem
from armtraj._model.viscosity import gomi_osu, mean_abs_torque

H_MOVE = dict(start_angles=np.radians([20, 100]), end_angles=np.radians([80, 40]), duration=0.5)
S_MOVE = dict(start_angles=np.radians([10, 90]), end_angles=np.radians([60, 60]), duration=0.8, plane="sagittal")

# the residual certificate (the default is the cost certificate): this file tests the residual machinery
RESIDUAL = SolverOptions(certificate="residual")


@pytest.mark.parametrize("crit,move", [("tc", H_MOVE), ("ctc", S_MOVE)])
def test_all_methods_reach_the_same_optimum(crit, move):
    costs = {m: armtraj.solve(crit, method=m, options=RESIDUAL, **move) for m in ("galerkin", "newton", "wada2001")}
    ref = costs["galerkin"].cost
    for m, r in costs.items():
        assert r.converged and r.status == "converged", m
        assert r.cost == pytest.approx(ref, rel=1e-10), m
        assert r.ep_residual_rel <= 1e-6


def test_constant_inertia_limit_is_the_angle_jerk_quintic(arm):
    """With massless links (inertias only) and no gravity, tau = M theta'' with M constant:
    the minimum torque change trajectory is the quintic, with cost 360/T^5 * d^T M^2 d."""
    light = armtraj.Arm.idealized(arm, M1=1e-12, M2=1e-12)  # outside the human range on purpose
    ths, thf, T = np.array([0.3, 1.9]), np.array([1.2, 0.9]), 0.45
    r = armtraj.solve("tc", start_angles=ths, end_angles=thf, duration=T, arm=light)
    M = np.array([[light.I1 + light.I2, light.I2], [light.I2, light.I2]])
    d = thf - ths
    assert r.cost == pytest.approx(360 / T**5 * d @ M @ M @ d, rel=1e-9)
    np.testing.assert_allclose(r.trajectory.coeffs, 0, atol=1e-9)


def test_cost_converges_geometrically_with_K(arm):
    prob = Problem.point_to_point(arm, "horizontal", 0.5, H_MOVE["start_angles"], H_MOVE["end_angles"], arm.B)

    def cost(K):
        sol = solve_fixed_B(prob, K, "galerkin", polish=False)
        return sol.layout.trajectory(sol.u).cost("ctc", viscosity=arm.B)

    ref = cost(48)
    Ks = np.array([4, 8, 12, 16, 20])
    err = np.array([abs(cost(K) - ref) / ref for K in Ks])
    assert np.all(np.diff(np.log(err)) < -1.0), err  # each +4 cuts the error by > e
    slope = np.polyfit(Ks, np.log(err), 1)[0]
    assert slope < -0.6, (slope, err)  # geometric rate
    assert err[-1] < 1e-8


def test_euler_poisson_residual_falls_as_K_grows(arm):
    prob = Problem.point_to_point(
        arm, "horizontal", 0.5, H_MOVE["start_angles"], H_MOVE["end_angles"], np.zeros((2, 2))
    )
    sols = [solve_fixed_B(prob, K, "newton") for K in (24, 32, 40, 48)]
    rel = [ep_residual(s.layout, s.u)[1] for s in sols]
    assert all(b < a / 3 for a, b in zip(rel, rel[1:])), rel


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_gomi_osu_viscosity_is_a_fixed_point(plane):
    move = H_MOVE if plane == "horizontal" else S_MOVE
    r = armtraj.solve("ctc", **move)
    B = gomi_osu(mean_abs_torque(r.trajectory))
    np.testing.assert_allclose(r.viscosity, B, atol=1e-11)
    assert r.viscosity_iterations >= 1
    assert r.cost == pytest.approx(r.trajectory.cost("ctc"), rel=1e-10)  # cost with its own Gomi-Osu B


@pytest.mark.parametrize("crit", ["tc", "ctc"])
def test_boundary_conditions_hold_exactly(crit):
    r = armtraj.solve(crit, **S_MOVE)
    q = r.trajectory.derivatives([0.0, S_MOVE["duration"]], 2)
    np.testing.assert_allclose(q[0], [S_MOVE["start_angles"], S_MOVE["end_angles"]], atol=1e-14)
    np.testing.assert_allclose(q[1:], 0, atol=1e-11)


def test_each_solution_is_optimal_for_its_criterion():
    kw = dict(start=(-0.2, 0.3), end=(0.15, 0.5), duration=0.6)
    tr = {
        c: armtraj.solve(c, **kw, viscosity="table" if c == "ctc" else None).trajectory
        for c in ("hj", "aj", "tc", "ctc")
    }
    for other in ("hj", "aj", "ctc"):
        assert tr["tc"].cost("tc") < tr[other].cost("tc")
    for other in ("hj", "aj", "tc"):
        assert tr["ctc"].cost("ctc", viscosity="table") < tr[other].cost("ctc", viscosity="table")


def test_solution_is_a_local_minimum(rng):
    r = armtraj.solve("ctc", viscosity="table", **H_MOVE)
    traj = r.trajectory
    base = traj.cost("ctc", viscosity="table")
    for _ in range(5):
        c = traj.coeffs + rng.normal(0, 1e-4, traj.coeffs.shape) / (1 + np.arange(len(traj.coeffs)))[:, None] ** 2
        pert = armtraj.SpectralTrajectory(traj.arm, traj.plane, traj.duration, traj.theta_start, traj.theta_end, c)
        assert pert.cost("ctc", viscosity="table") > base


def test_non_convergence_is_reported_never_hidden():
    with pytest.raises(ConvergenceError, match="residual") as exc:
        armtraj.solve("tc", basis_size=4, options=RESIDUAL, **H_MOVE)
    assert exc.value.result is not None and not exc.value.result.converged
    r = armtraj.solve("tc", basis_size=4, throw=False, options=RESIDUAL, **H_MOVE)
    assert not r.converged and r.status == "residual-too-large"
    assert r.ep_residual_rel > 1e-6 and "exceeds ep_tol" in r.message
    r = armtraj.solve("tc", throw=False, options=SolverOptions(max_iter=1, basis_size=24), **H_MOVE)
    assert not r.converged and r.status == "not-converged"


def test_viscosity_iteration_limit_is_reported():
    r = armtraj.solve("ctc", throw=False, options=SolverOptions(viscosity_max_iter=1), **H_MOVE)
    assert not r.converged and r.status == "viscosity-not-converged"


def test_result_fields():
    r = armtraj.solve("ctc", samples=11, options=RESIDUAL, **H_MOVE)
    assert r.method == "galerkin" and isinstance(r.basis_size, int)
    assert r.t.shape == (11,) and r.theta.shape == r.hand.shape == r.torque.shape == (11, 2)
    assert r.ep_residual_max >= 0 and len(r.residual_history) >= r.iterations > 0
    assert r.viscosity.shape == (2, 2) and r.solve_time_s > 0


def test_bad_solver_input():
    with pytest.raises(InputError, match="B = 0 by definition"):
        armtraj.solve("tc", viscosity="table", **H_MOVE)
    with pytest.raises(InputError, match="method"):
        armtraj.solve("tc", method="magic", **H_MOVE)
    with pytest.raises(InputError, match="basis_size"):
        armtraj.solve("tc", basis_size=2.5, **H_MOVE)
    with pytest.raises(InputError, match="viscosity"):
        armtraj.solve("ctc", viscosity="sticky", **H_MOVE)
    with pytest.raises(InputError, match="elbow"):
        armtraj.solve("ctc", start_angles=[0.1, -0.2], end_angles=[0.5, 1.0], duration=0.5)


def test_import_and_first_solve_do_not_load_sympy():
    import subprocess
    import sys

    code = (
        "import sys, armtraj; armtraj.solve('ctc', start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.6); "
        "print('sympy' in sys.modules, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
