"""Solver settings, kept apart from the problem: :class:`SolverOptions` and :class:`TimeOptions`.

Frozen dataclasses (as optimistix's solvers): a solve never changes them, and
``dataclasses.replace`` derives a variant. :func:`resolve_options` applies the
``method=``/``basis_size=`` overrides of the entry points and validates.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from armtraj._errors import InputError
from armtraj._validate import choice, shown

__all__ = ["SolverOptions", "TimeOptions", "METHODS", "CERTIFICATES", "resolve_options", "check_basis_size"]

METHODS = ("galerkin", "wada2001", "newton")
CERTIFICATES = ("auto", "residual", "cost")


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the Euler–Poisson solver, kept apart from the problem.

    Attributes
    ----------
    method : {"galerkin", "wada2001", "newton"}
        See the module documentation; all reach the same optimum.
    basis_size : int or "auto"
        K, the highest Jacobi index (K + 1 functions per joint). ``"auto"``
        raises K through ``auto_sizes`` until the certificate meets ``ep_tol``.
    ep_tol : float
        Required relative Euler–Poisson residual ``ep_residual_rel``.
    tol : float
        Inner tolerance: relative Newton decrement (galerkin) or relative
        coefficient change (wada2001, newton).
    max_iter : int
        Iteration limit of the inner method at one K.
    collocation_points : int or None
        M (M + 1 equally spaced points) of the collocation methods;
        default ``4 (K + 1)``.
    viscosity_tol : float
        Gomi–Osu fixed point: stop when B changes by less than this (N·m·s/rad).
    viscosity_max_iter : int
        Gomi–Osu fixed point iteration limit (with the ``"cost"`` certificate:
        per basis size).
    auto_sizes, auto_sizes_via : tuple of int
        The K tried by ``"auto"`` for point-to-point and via-point problems
        (segments between via points are shorter and need fewer functions).
    certify : bool
        False skips the collocation polish and the Euler–Poisson certificate
        (a search that needs only the trajectory, e.g. via-point extraction,
        uses it with a fixed K); the result then never counts as converged.
    certificate : {"auto", "cost", "residual"}
        What a converged solution guarantees. ``"cost"``: the cost is
        resolved, i.e. enriching the basis from K to the next size changes it
        by at most ``cost_tol`` (relative; predicted by one Newton step in the
        larger basis and checked by taking it); the enriched solution is
        returned (``galerkin`` only). ``"residual"``: the pointwise
        Euler–Poisson residual of Eq. (21) meets ``ep_tol`` (demanding: it
        involves sixth derivatives and needs K of 24-64 and the collocation
        polish; several times slower). ``"auto"`` (default): ``"cost"`` for
        ``galerkin``, ``"residual"`` for the collocation methods (which have
        no cost certificate). Both agree to 1e-9 in the cost; see docs/solver.md.
    cost_tol : float
        Relative cost change allowed by the ``"cost"`` certificate (with the
        Gomi–Osu rule a tenth of it is required: B follows the trajectory to
        first order, so the cost converges less steadily in K).
    cost_sizes, cost_sizes_via : tuple of int
        The K tried in turn by the ``"cost"`` certificate with ``basis_size="auto"``
        (point-to-point and via-point problems); each level enriches to the next.
    """

    method: str = "galerkin"
    basis_size: int | str = "auto"
    ep_tol: float = 1e-6
    tol: float = 1e-12
    max_iter: int = 200
    collocation_points: int | None = None
    viscosity_tol: float = 1e-12
    viscosity_max_iter: int = 50
    auto_sizes: tuple = (24, 32, 40, 48, 56, 64, 80, 96, 128, 160)
    auto_sizes_via: tuple = (12, 16, 20, 24, 32, 40, 48, 64, 80)
    certify: bool = True
    certificate: str = "auto"
    cost_tol: float = 1e-9
    cost_sizes: tuple = (12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160)
    cost_sizes_via: tuple = (8, 12, 16, 20, 24, 32, 40, 48, 64, 80)

    def __post_init__(self):
        # every setting is checked here, at construction, before any work (the entry points also
        # apply their method=/basis_size= overrides and the certificate/method pairing)
        object.__setattr__(self, "method", choice("options.method", self.method, METHODS))
        object.__setattr__(self, "certificate", choice("options.certificate", self.certificate, CERTIFICATES))
        if self.basis_size != "auto":
            object.__setattr__(self, "basis_size", check_basis_size(self.basis_size, "options.basis_size"))
        for name in ("ep_tol", "tol", "cost_tol"):
            _check_fraction(name, getattr(self, name))
        _check_positive("viscosity_tol", self.viscosity_tol)
        for name in ("max_iter", "viscosity_max_iter"):
            _check_count(name, getattr(self, name))
        if self.collocation_points is not None:
            _check_count("collocation_points", self.collocation_points, 4)
        for name in ("auto_sizes", "auto_sizes_via", "cost_sizes", "cost_sizes_via"):
            _check_sizes(name, getattr(self, name))
        if not isinstance(self.certify, bool):
            raise InputError(f"options.certify: expected True or False, got {shown(self.certify)}")

    def levels(self, n_seg: int) -> list:
        """Basis sizes of the ``"cost"`` certificate: each level solves at one and enriches to the next.

        With a fixed ``basis_size`` K: [K, K + 8] (the enrichment only estimates).
        """
        if self.basis_size != "auto":
            K = int(self.basis_size)
            return [K, K + 8]
        return [int(k) for k in (self.cost_sizes if n_seg == 1 else self.cost_sizes_via)]


@dataclass(frozen=True)
class TimeOptions:
    """Settings of the via-time optimization.

    Attributes
    ----------
    beta : float
        β of the ``wada2004`` iteration (s): the total lengthening per
        iteration before the durations are scaled back (0.65 in the paper).
    time_tol : float
        ``wada2004``: stop when no via time moves by more than this (s).
        ``optimal``: stop when the derivatives ∂C*/∂tᵢ agree to this
        relative spread.
    max_iter : int
        Iteration limit of either method.
    min_fraction : float
        Smallest segment duration as a fraction of the mean (``optimal``'s
        bound and the random initial times' floor).
    """

    beta: float = 0.65
    time_tol: float = 1e-6
    max_iter: int = 200
    min_fraction: float = 0.05

    def __post_init__(self):
        _check_positive("beta", self.beta, "time_options")
        _check_positive("time_tol", self.time_tol, "time_options")
        _check_count("max_iter", self.max_iter, 1, "time_options")
        _check_fraction("min_fraction", self.min_fraction, "time_options")


def _real(value) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_fraction(name, value, owner="options"):
    if not (_real(value) and 0 < float(value) < 1):
        raise InputError(f"{owner}.{name}: expected a number in (0, 1), got {shown(value)}")


def _check_positive(name, value, owner="options"):
    if not (_real(value) and math.isfinite(float(value)) and float(value) > 0):
        raise InputError(f"{owner}.{name}: expected a positive finite number, got {shown(value)}")


def _check_count(name, value, minimum=1, owner="options"):
    if not (_real(value) and float(value) == int(value) and int(value) >= minimum and int(value) <= 10**6):
        raise InputError(f"{owner}.{name}: expected an integer from {minimum} to 1000000, got {shown(value)}")


def _check_sizes(name, value, owner="options"):
    ok = (
        isinstance(value, (tuple, list))
        and len(value) >= 2
        and all(_real(k) and float(k) == int(k) and 4 <= int(k) <= 200 for k in value)
    )
    if not ok or any(b <= a for a, b in zip(value, value[1:])):
        raise InputError(f"{owner}.{name}: expected at least two increasing integers from 4 to 200, got {shown(value)}")


def resolve_options(options, method, basis_size) -> SolverOptions:
    """SolverOptions with the method= and basis_size= overrides applied and validated.

    The options are immutable, so the resolution of a given (options, method, basis_size) is
    computed once: every solve asks for it, and building and validating the variants costs more
    than a compiled Newton iteration.
    """
    try:
        return _resolve_cached(options, method, basis_size)
    except TypeError:  # unhashable arguments (not options we accept): _resolve says what is wrong
        return _resolve(options, method, basis_size)


@functools.lru_cache(maxsize=64)
def _resolve_cached(options, method, basis_size) -> SolverOptions:
    return _resolve(options, method, basis_size)


def _resolve(options, method, basis_size) -> SolverOptions:
    opts = options or SolverOptions()
    if not isinstance(opts, SolverOptions):
        raise InputError(f"options: expected an armtraj.SolverOptions, got {type(opts).__name__}")
    if method is not None:
        opts = dataclasses.replace(opts, method=choice("method", method, METHODS))
    if basis_size is not None:
        opts = dataclasses.replace(opts, basis_size=check_basis_size(basis_size))
    opts = dataclasses.replace(opts, certificate=choice("options.certificate", opts.certificate, CERTIFICATES))
    if opts.certificate == "auto":
        opts = dataclasses.replace(opts, certificate="cost" if opts.method == "galerkin" else "residual")
    if opts.certificate == "cost" and opts.method != "galerkin":
        raise InputError(f"options.certificate: 'cost' needs method 'galerkin', got method {opts.method!r}")
    if not (isinstance(opts.cost_tol, (int, float)) and 0 < opts.cost_tol < 1):
        raise InputError(f"options.cost_tol: expected a number in (0, 1), got {shown(opts.cost_tol)}")
    return opts


def check_basis_size(k, name: str = "basis_size"):
    """``"auto"`` or K as an int from 4 to 200 (K + 1 Jacobi functions per joint)."""
    if isinstance(k, str) and k.strip().lower() == "auto":
        return "auto"
    try:
        kk = int(k)
    except (TypeError, ValueError, OverflowError):
        raise InputError(
            f"{name}: expected 'auto' or an integer from 4 to 200 (the basis size K), got {shown(k)}"
        ) from None
    if kk != k and not (isinstance(k, str) and k.strip().isdigit()) or not 4 <= kk <= 200:
        raise InputError(f"{name}: expected 'auto' or an integer from 4 to 200 (the basis size K), got {shown(k)}")
    return kk
