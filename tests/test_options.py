"""SolverOptions and TimeOptions (armtraj._solvers.options): every setting checked at construction."""

import numpy as np
import pytest

import armtraj
from armtraj import InputError, SolverOptions, TimeOptions


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(ep_tol=-1), r"options.ep_tol: expected a number in \(0, 1\), got -1$"),
        (dict(tol=float("nan")), "options.tol: .* got nan"),
        (dict(cost_tol=1.5), "options.cost_tol"),
        (dict(max_iter=0), "options.max_iter: expected an integer"),
        (dict(max_iter=2.5), "options.max_iter"),
        (dict(viscosity_tol=-1e-3), "options.viscosity_tol: expected a positive finite number, got -0.001"),
        (dict(viscosity_max_iter=-1), "options.viscosity_max_iter"),
        (dict(cost_sizes=(8, 6)), "options.cost_sizes: expected at least two increasing integers"),
        (dict(auto_sizes=(2, 4)), "options.auto_sizes"),
        (dict(basis_size=2.5), "options.basis_size: expected 'auto' or an integer from 4 to 200"),
        (dict(method="magic"), "options.method: unknown value"),
        (dict(certificate="energy"), "options.certificate: unknown value"),
        (dict(certify="yes"), "options.certify: expected True or False"),
        (dict(collocation_points=1), "options.collocation_points"),
    ],
)
def test_bad_solver_options_are_rejected_at_construction(kw, match):
    with pytest.raises(InputError, match=match):
        SolverOptions(**kw)


def test_numbers_in_messages_are_plain():
    with pytest.raises(InputError) as exc:
        SolverOptions(ep_tol=np.float64(-0.245))
    assert "np.float64" not in str(exc.value) and "-0.245" in str(exc.value)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(beta=-1), "time_options.beta: expected a positive finite number, got -1"),
        (dict(beta=float("nan")), "time_options.beta"),
        (dict(time_tol=0), "time_options.time_tol"),
        (dict(max_iter=0), "time_options.max_iter"),
        (dict(min_fraction=1.0), "time_options.min_fraction"),
    ],
)
def test_bad_time_options_are_rejected_at_construction(kw, match):
    with pytest.raises(InputError, match=match):
        TimeOptions(**kw)


def test_good_options_and_their_canonical_form():
    o = SolverOptions(certificate="Cost", method="GALERKIN", basis_size="12")
    assert (o.certificate, o.method, o.basis_size) == ("cost", "galerkin", 12)
    assert SolverOptions().certificate == "auto"
    r = armtraj.solve("tc", start_angles=[0.3, 1.2], end_angles=[0.6, 1.0], duration=0.5, method="newton")
    assert r.ep_residual_rel is not None and r.cost_change is None  # auto: residual for collocation
