"""The generated Euler–Poisson code: reproducible from SymPy, and correct."""

import os
import sys

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

import armtraj
from armtraj._basis._generated import euler_poisson as gen
from armtraj._solvers.kernels.piecewise import segment_states as _states
from armtraj._solvers.problem import Layout, Problem
from armtraj._basis.jacobi import basis

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "golden"))

import record_symbolic  # noqa: E402


@pytest.mark.slow
def test_committed_code_matches_a_fresh_derivation():
    """Minutes of SymPy: with -m slow. The default suite runs the stamp test below instead."""
    pytest.importorskip("sympy")
    from armtraj._basis import symbolic as _symbolic

    assert _symbolic.OUTPUT.read_text() == _symbolic.generate(), (
        "armtraj/_basis/_generated/euler_poisson.py is stale: run python -m armtraj._basis.symbolic"
    )
    assert record_symbolic.digests() == record_symbolic.recorded(), (
        "the derivation checks; record that: python tests/golden/record_symbolic.py"
    )


@pytest.mark.slow
def test_the_compiled_collocation_expressions_are_their_numpy_forms_bit_for_bit(rng):
    """ep_terms and ep_affine, compiled as loops, give what their vectorised NumPy forms (which the
    generator writes for ep_jac) give from the same derivation, to the last bit (minutes of SymPy)."""
    pytest.importorskip("sympy")
    from sympy.printing.numpy import NumPyPrinter
    from armtraj._basis import symbolic as _symbolic

    derived = _symbolic.derive()
    printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    q = rng.normal(0, 1, (7, 2, 301)) * np.array([1, 3, 20, 200, 2e3, 2e4, 2e5])[:, None, None]
    arm = armtraj.Arm()
    for name in _symbolic.COLLOCATION:
        space = {"numpy": np, "np": np}
        exec(_symbolic._emit_function(name, derived[name], printer), space)  # noqa: S102 - generated here
        for B, g in ((np.zeros((2, 2)), 0.0), (arm.B, 9.81)):
            want = space[name](_params(arm, B, g), q)
            assert getattr(gen, name)(_params(arm, B, g), q).tobytes() == want.tobytes(), name


def test_generator_and_generated_code_are_those_last_checked_against_a_fresh_derivation():
    """Neither symbolic.py nor the file it generates changed since the fresh derivation last equalled
    the committed file (tests/golden/symbolic.json, written only then by tests/golden/record_symbolic.py)."""
    changed = [f for f, h in record_symbolic.digests().items() if record_symbolic.recorded().get(f) != h]
    assert not changed, (
        f"{changed} changed since the derivation was last checked: run "
        "python tests/golden/record_symbolic.py (minutes; it re-derives and re-stamps)"
    )


def _params(arm, B, g):
    return (arm.M1, arm.M2, arm.L1, arm.L2, arm.S1, arm.S2, arm.I1, arm.I2, B[0, 0], B[0, 1], B[1, 0], B[1, 1], g)


@pytest.fixture
def sample(rng):
    q = rng.normal(0, 1, (7, 2, 9)) * np.array([1, 3, 20, 200, 2e3, 2e4, 2e5])[:, None, None]
    q[0] = rng.uniform(0.2, 2.5, (2, 9))
    return q


@pytest.mark.parametrize("g", [0.0, 9.8])
def test_taudot_matches_hand_written_dynamics(arm, rng, sample, g):
    B = rng.normal(0, 1, (2, 2))
    plane = "sagittal" if g else "horizontal"
    q = sample
    ref = armtraj.torque_rate(arm, q[0].T, q[1].T, q[2].T, q[3].T, plane, B).T
    np.testing.assert_allclose(gen.taudot(_params(arm, B, g), q), ref, rtol=1e-12, atol=1e-9)


def test_gradient_and_hessian_match_finite_differences(arm, sample):
    p = _params(arm, arm.B, 9.8)
    q = sample[:4].copy()
    G = gen.taudot_grad(p, q)  # (2, 8, m)
    H = gen.taudot_hess(p, q)  # (2, 8, 8, m)
    for k in range(8):
        n, j = divmod(k, 2)
        h = 1e-6 * max(1.0, np.abs(q[n, j]).max())
        qp, qm = q.copy(), q.copy()
        qp[n, j] += h
        qm[n, j] -= h
        fd = (gen.taudot(p, qp) - gen.taudot(p, qm)) / (2 * h)
        np.testing.assert_allclose(G[:, k], fd, rtol=1e-6, atol=1e-6 * np.abs(G).max())
        fdg = (gen.taudot_grad(p, qp) - gen.taudot_grad(p, qm)) / (2 * h)
        np.testing.assert_allclose(H[:, :, k], fdg, rtol=1e-6, atol=1e-6 * np.abs(H).max())


def test_affine_split_and_jacobian_are_consistent_with_E(arm, sample):
    p = _params(arm, arm.B, 9.8)
    q = sample
    t = gen.ep_terms(p, q)
    E = t[:, 0] - t[:, 1] + t[:, 2] - t[:, 3]
    aff = gen.ep_affine(p, q)
    A = aff[:12].reshape(3, 2, 2, -1)
    recon = aff[12:] + np.einsum("nijm,njm->im", A, q[4:7])
    np.testing.assert_allclose(recon, E, rtol=1e-10, atol=1e-10 * np.abs(E).max())
    dE = gen.ep_jac(p, q)
    for n in range(7):
        for j in range(2):
            h = 1e-6 * max(1.0, np.abs(q[n, j]).max())
            qp, qm = q.copy(), q.copy()
            qp[n, j] += h
            qm[n, j] -= h
            tp, tm = gen.ep_terms(p, qp), gen.ep_terms(p, qm)
            fd = ((tp[:, 0] - tp[:, 1] + tp[:, 2] - tp[:, 3]) - (tm[:, 0] - tm[:, 1] + tm[:, 2] - tm[:, 3])) / (2 * h)
            np.testing.assert_allclose(dE[n, :, j], fd, rtol=1e-5, atol=1e-6 * np.abs(dE[n, :, j]).max() + 1e-6)


@pytest.mark.parametrize("plane", ["horizontal", "sagittal"])
def test_E_is_the_variational_derivative_of_the_cost(arm, plane):
    """d/de C(theta + e*eta) = 1/2 * integral E . eta dt for eta vanishing to 2nd order at the ends."""
    T = 0.6
    coeffs = np.array([[0.05, -0.03], [0.02, 0.04], [-0.01, 0.01]])
    prob = Problem.point_to_point(arm, plane, T, np.array([0.3, 1.5]), np.array([1.0, 0.7]), arm.B)
    layout = Layout(prob, 4)
    x, w = leggauss(120)
    s, w = (x + 1) / 2, w / 2
    eta = np.array([[0.0, 0.0], [0.3, -0.2], [0.1, 0.25], [0.0, 0.0], [0.05, 0.0]])  # coefficient direction

    def cost(c):
        q = _states(layout, 0, s, layout.pack(c[None]), 3)[0]
        return 0.5 * T * np.sum(w * np.sum(gen.taudot(prob.params, q) ** 2, axis=0))

    c0 = np.zeros((5, 2))
    c0[:3] = coeffs
    h = 1e-6
    dC = (cost(c0 + h * eta) - cost(c0 - h * eta)) / (2 * h)
    q = _states(layout, 0, s, layout.pack(c0[None]), 6)[0]
    terms = gen.ep_terms(prob.params, q)
    E = terms[:, 0] - terms[:, 1] + terms[:, 2] - terms[:, 3]  # (2, m)
    eta_t = (basis(s, 4, 0)[0] @ eta).T  # (2, m)
    assert 0.5 * T * np.sum(w * np.sum(E * eta_t, axis=0)) == pytest.approx(dC, rel=1e-7)


def test_constant_inertia_limit(arm):
    """With vanishing masses and gravity off, E = -2 d^3/dt^3 (M^T M theta''') with M constant."""
    light = armtraj.Arm.idealized(arm, M1=1e-300, M2=1e-300)  # outside the human range on purpose
    p = _params(light, np.zeros((2, 2)), 0.0)
    q = np.random.default_rng(1).normal(size=(7, 2, 5))
    t = gen.ep_terms(p, q)
    E = t[:, 0] - t[:, 1] + t[:, 2] - t[:, 3]
    M = np.array([[light.I1 + light.I2, light.I2], [light.I2, light.I2]])
    np.testing.assert_allclose(E, -2 * (M.T @ M) @ q[6], rtol=1e-12)


_UNCOMPILED = r"""
import json, sys
import numpy as np
from armtraj._basis._generated import euler_poisson as gen
import armtraj
rng = np.random.default_rng(5)
q = rng.normal(0, 1, (4, 2, 3, 7))
p = (1.5, 1.3, 0.3, 0.33, 0.13, 0.16, 0.06, 0.08, np.array([[0.6], [0.2], [0.9]]), 0.2, 0.3, 0.7, 9.8)
out = {name: getattr(gen, name)(p, q).tolist() for name in ("taudot", "taudot_grad", "taudot_hess",
                                                           "galerkin_point")}
# the collocation expressions: derivatives up to the sixth, numbers for parameters
q7 = rng.normal(0, 1, (7, 2, 9))
p7 = tuple(float(v) if np.ndim(v) == 0 else 0.6 for v in p)
out.update({name: getattr(gen, name)(p7, q7).tolist() for name in ("ep_terms", "ep_affine")})
r = armtraj.solve("ctc", (-0.15, 0.30), (0.20, 0.45), 0.6, viscosity="table", basis_size=8,
                  options=armtraj.SolverOptions(certificate="cost"), throw=False)
out["cost"] = r.cost
out["iterations"] = r.iterations
# the stacked kernel's loops and the compiled mean |tau| of the Gomi-Osu rule
g = armtraj.solve("ctc", (-0.15, 0.30), (0.20, 0.45), 0.6, basis_size=8,
                  options=armtraj.SolverOptions(certificate="cost", viscosity_max_iter=3), throw=False)
out["cost_gomi"] = g.cost
out["viscosity"] = np.asarray(g.viscosity).tolist()
# the piecewise kernel's loops: three segments (the banded solve), the duration gradient of the result
v = armtraj.solve_via("ctc", (-0.15, 0.35), (0.20, 0.40), 0.9, [(0.05, 0.48), (0.12, 0.40)], via_times=[0.3, 0.6],
                      viscosity="table", options=armtraj.SolverOptions(certificate="cost"),
                      throw=False)
out["via_cost"] = v.cost
out["via_iterations"] = v.iterations
out["via_status"] = v.status
out["via_duration_gradient"] = np.asarray(v.duration_gradient).tolist()
out["compiled"] = hasattr(gen.taudot_loop, "signatures")
json.dump(out, sys.stdout)
"""


def _run_kernels(env_extra):
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, **env_extra)
    res = subprocess.run([sys.executable, "-c", _UNCOMPILED], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout)


def test_compiled_kernels_equal_their_uncompiled_python_source():
    """One source: the generated loops, the stacked and piecewise kernels' loops and the mean |tau| of the
    Gomi-Osu rule run as plain Python under NUMBA_DISABLE_JIT=1 (so that coverage sees them) and give what the
    compiled ones give, to the last bits."""
    plain = _run_kernels({"NUMBA_DISABLE_JIT": "1"})
    fast = _run_kernels({"NUMBA_DISABLE_JIT": "0"})
    assert not plain["compiled"] and fast["compiled"]
    for name in ("taudot", "taudot_grad", "taudot_hess", "galerkin_point", "ep_terms", "ep_affine"):
        a, b = np.asarray(plain[name]), np.asarray(fast[name])
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14 * np.abs(a).max(), err_msg=name)
    assert plain["cost"] == pytest.approx(fast["cost"], rel=1e-13)
    assert plain["iterations"] == fast["iterations"]
    assert plain["cost_gomi"] == pytest.approx(fast["cost_gomi"], rel=1e-13)
    np.testing.assert_allclose(plain["viscosity"], fast["viscosity"], rtol=1e-13)
    assert plain["via_status"] == fast["via_status"] == "converged"
    assert plain["via_cost"] == pytest.approx(fast["via_cost"], rel=1e-13)
    assert plain["via_iterations"] == fast["via_iterations"]
    np.testing.assert_allclose(plain["via_duration_gradient"], fast["via_duration_gradient"], rtol=1e-12)


def test_compile_all_leaves_every_kernel_ready():
    gen.compile_all()
    assert gen.kernels_cached() is True
    assert all(loop.signatures for loop in gen.LOOPS)
    assert {f.__name__ for f in gen.NEWTON_LOOPS} == {
        f"{n}_loop" for n in ("taudot", "taudot_grad", "taudot_hess", "galerkin_point")
    }
    assert {f.__name__ for f in gen.COLLOCATION_LOOPS} == {"ep_terms_loop", "ep_affine_loop"}
    assert gen.LOOPS == gen.NEWTON_LOOPS + gen.COLLOCATION_LOOPS


def test_parameter_columns_vary_along_the_third_axis(rng):
    """A viscosity given per movement ((R, 1) columns) is that movement's, as in the stacked kernel."""
    q = rng.normal(0, 1, (4, 2, 3, 5))
    base = [1.5, 1.3, 0.3, 0.33, 0.13, 0.16, 0.06, 0.08, 0.6, 0.2, 0.3, 0.7, 9.8]
    cols = list(base)
    cols[8] = np.array([[0.6], [1.6], [2.6]])
    got = gen.galerkin_point(tuple(cols), q)
    for r, b11 in enumerate((0.6, 1.6, 2.6)):
        one = list(base)
        one[8] = b11
        np.testing.assert_array_equal(got[:, r], gen.galerkin_point(tuple(one), q[:, :, r]))
