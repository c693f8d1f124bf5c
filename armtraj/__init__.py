"""armtraj: optimal trajectories of the two-link human arm.

Predicts the trajectories that optimality principles give for point-to-point
arm movements in the horizontal and sagittal planes: minimum hand jerk,
minimum angle jerk, minimum torque change and minimum commanded torque
change (Wada et al. 2001), the last two by a certified Euler–Poisson
spectral solver. Units are SI throughout (m, kg, s, rad, N·m); frames and
conventions are those of docs/conventions.md.

>>> import armtraj
>>> r = armtraj.solve("ctc", start=(-0.1, 0.35), end=(0.2, 0.45), duration=0.6)
>>> r.converged
True
"""

from armtraj._model.arm import Arm, PRESETS, get_arm
from armtraj._errors import ArmtrajError, ConvergenceError, InputError, MissingDependencyError
from armtraj._model.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    hand_derivatives,
    joint_derivatives,
)
from armtraj._model.dynamics import inverse_dynamics, torque_rate, forward_dynamics, simulate, mass_matrix
from armtraj._model.criteria import CRITERIA
from armtraj._trajectory import (
    Trajectory,
    PiecewiseTrajectory,
    SpectralTrajectory,
    HandJerkTrajectory,
    HandSplineTrajectory,
)
from armtraj._solvers.options import SolverOptions, TimeOptions
from armtraj._solvers.point_to_point import solve, SolveResult
from armtraj._solvers.via import solve_via, ViaResult, replan, rescale
from armtraj._solvers.batch import BatchResult, solve_many
from armtraj.analysis.extract import extract_via_points, ExtractionResult
from armtraj import data  # noqa: F401  (armtraj.data.path(name): the example files of the docs)

from armtraj._version import __version__ as __version__  # noqa: E402  (the explicit re-export form)

__all__ = [
    "Arm",
    "PRESETS",
    "get_arm",
    "ArmtrajError",
    "ConvergenceError",
    "InputError",
    "MissingDependencyError",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "hand_derivatives",
    "joint_derivatives",
    "inverse_dynamics",
    "torque_rate",
    "forward_dynamics",
    "simulate",
    "mass_matrix",
    "Trajectory",
    "PiecewiseTrajectory",
    "SpectralTrajectory",
    "HandJerkTrajectory",
    "HandSplineTrajectory",
    "CRITERIA",
    "solve",
    "SolveResult",
    "SolverOptions",
    "solve_via",
    "ViaResult",
    "TimeOptions",
    "replan",
    "rescale",
    "solve_many",
    "BatchResult",
    "extract_via_points",
    "ExtractionResult",
]
