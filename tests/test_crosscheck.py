"""Independent cross-check: armtraj's spectral solver against CasADi + IPOPT direct collocation.

The reference (tests/casadi_reference.py) shares no code with armtraj: its
dynamics are written out again, dtau/dt comes from CasADi's automatic
differentiation, and it solves the discretized optimal-control problem with
IPOPT. Both must find the same optimum.
"""

import numpy as np
import pytest

import armtraj

casadi_reference = pytest.importorskip("casadi_reference")

ARM = armtraj.Arm()
ARM_DICT = {k: getattr(ARM, k) for k in ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")}

# (criterion, plane, start deg, end deg, duration s, viscosity)
CASES = [
    ("tc", "horizontal", (20, 100), (80, 40), 0.5, None),
    ("tc", "sagittal", (10, 90), (60, 60), 0.8, None),
    ("tc", "horizontal", (-10, 140), (70, 25), 1.6, None),
    ("ctc", "horizontal", (20, 100), (80, 40), 0.5, "table"),
    ("ctc", "horizontal", (45, 30), (100, 150), 0.3, "gomi-osu"),
    ("ctc", "sagittal", (30, 120), (80, 30), 1.2, "gomi-osu"),
    ("ctc", "sagittal", (100, 40), (0, 100), 2.0, "table"),
    ("ctc", "horizontal", (60, 160), (0, 20), 0.25, np.array([[2.0, 0.5], [0.5, 2.5]])),
]


def _ids():
    return [f"{c}-{p}-{s}-{e}-{T}s-{v if isinstance(v, str) or v is None else 'B'}" for c, p, s, e, T, v in CASES]


_REFERENCES: dict = {}


def _reference(crit, plane, ths, thf, T, visc):
    """The CasADi/IPOPT optimum of a case, solved once per test session."""
    key = (crit, plane, tuple(ths), tuple(thf), T, repr(visc))
    if key not in _REFERENCES:
        if isinstance(visc, str) and visc == "gomi-osu":
            _REFERENCES[key] = casadi_reference.reference_cost(ARM_DICT, plane, ths, thf, T, viscosity="gomi-osu")
        else:
            B = np.zeros((2, 2)) if visc is None else (ARM.B if isinstance(visc, str) else visc)
            _REFERENCES[key] = casadi_reference.reference_cost(ARM_DICT, plane, ths, thf, T, B=B)
    return _REFERENCES[key]


@pytest.mark.parametrize("certificate", ["residual", "cost"])
@pytest.mark.parametrize("crit,plane,start,end,T,visc", CASES, ids=_ids())
def test_cost_agrees_with_casadi_ipopt(crit, plane, start, end, T, visc, certificate):
    ths, thf = np.radians(start), np.radians(end)
    ours = armtraj.solve(
        crit,
        start_angles=ths,
        end_angles=thf,
        duration=T,
        plane=plane,
        viscosity=visc,
        options=armtraj.SolverOptions(certificate=certificate),
    )
    assert ours.converged
    ref = _reference(crit, plane, ths, thf, T, visc)
    if isinstance(visc, str) and visc == "gomi-osu":
        np.testing.assert_allclose(ours.viscosity, ref["B"], rtol=1e-7)
    assert ref["success"]
    assert ours.cost == pytest.approx(ref["cost"], rel=1e-7)
    # the trajectories agree too, not only the costs
    theta_ref = casadi_reference.evaluate_trajectory(ref, ours.t)[0]
    np.testing.assert_allclose(ours.theta, theta_ref, atol=1e-5)
