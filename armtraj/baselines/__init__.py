"""The comparison methods of Wada et al. (2001) and Wada & Kawato (2004), as baseline solvers.

Reconstructions of the methods the papers compare the Euler–Poisson spectral
solver (:func:`armtraj.solve`) with; details the papers leave out are chosen
and documented in each module and in docs/baselines.md:

:func:`newton_like`
    Newton iteration (collocation, scipy's solve_bvp) on the 12-state
    Euler–Poisson boundary-value problem, started from the angle-jerk
    trajectory; reports failure when it does not converge.
:func:`steepest_descent`
    Steepest descent with a quadratic penalty on the end conditions (after
    Nakano et al. 1999) on a piecewise-linear jerk, with a stopping rule on the
    relative decrease of the objective.
:func:`firm`
    The forward–inverse relaxation model (Wada & Kawato 1993): forward dynamics,
    smoothing of the torque command, compensation of the end/via errors, repeated;
    through via points at given times.

All take ``(arm, plane, theta_start, theta_end, duration, B)`` (rad, s, constant
viscosity B in N·m·s/rad, zeros for the torque-change criterion) and return a
:class:`BaselineResult` whose ``cost`` is ½∫Σ(dτ_i/dt)² dt (N²·m²/s) of the
returned trajectory. Pure numerics: nothing is printed.
"""

from armtraj.baselines._common import BaselineResult, FunctionTrajectory, ep_certificate, euler_poisson_along
from armtraj.baselines.firm import firm
from armtraj.baselines.newton_bvp import newton_like
from armtraj.baselines.steepest import steepest_descent

__all__ = [
    "BaselineResult",
    "FunctionTrajectory",
    "ep_certificate",
    "euler_poisson_along",
    "firm",
    "newton_like",
    "steepest_descent",
]
