"""What a solve found: one :class:`Status` enumeration, one table of messages, one :class:`Outcome`.

As SciPy's ``TERMINATION_MESSAGES`` and optimistix's ``RESULTS``: every
solver path reports through this module, so a status means the same whichever
kernel or certificate produced it, and ``converged`` is derived here only
(:attr:`Status.converged`). The string values are those of the JSON output.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Status", "MESSAGES", "Outcome", "judge"]


class Status(enum.StrEnum):
    """Outcome of a solve; the value is the ``status`` string of results and JSON files."""

    CLOSED_FORM = "closed-form"
    CONVERGED = "converged"
    NOT_CONVERGED = "not-converged"
    VISCOSITY_NOT_CONVERGED = "viscosity-not-converged"
    COST_NOT_CERTIFIED = "cost-not-certified"
    RESIDUAL_TOO_LARGE = "residual-too-large"
    NOT_A_MINIMUM = "not-a-minimum"
    TIMES_NOT_CONVERGED = "times-not-converged"

    @property
    def converged(self) -> bool:
        """True for the statuses whose result meets every tolerance it was asked for."""
        return self in (Status.CLOSED_FORM, Status.CONVERGED)


#: What each status guarantees, and the template of its message (filled by :func:`judge`).
MESSAGES = {
    Status.CLOSED_FORM: "closed-form solution",
    Status.CONVERGED: "{method}: {detail} {where}",
    Status.NOT_CONVERGED: "{method}: {detail} {where}",
    Status.VISCOSITY_NOT_CONVERGED: (
        "Gomi-Osu viscosity did not reach a fixed point in {viscosity_iterations} "
        "updates (last change {viscosity_change:.3g} N*m*s/rad)"
    ),
    Status.COST_NOT_CERTIFIED: (
        "cost changes by {cost_change:.3g} (relative) on enriching the basis at K = {K}, "
        "more than cost_tol {cost_tol:.3g} ({detail})"
    ),
    Status.RESIDUAL_TOO_LARGE: (
        "Euler-Poisson residual {ep_rel:.3g} (relative) exceeds ep_tol {ep_tol:.3g} at K = {K} (|E|max {ep_max:.3g})"
    ),
    Status.NOT_A_MINIMUM: (
        "{method}: a stationary point of the cost that is not its minimum: {minimum} "
        "(K = {K}); the galerkin method finds the minimum"
    ),
    Status.TIMES_NOT_CONVERGED: "via-time optimization ({times}) did not converge in {iterations} iterations",
}
#: The default of the list fields of :class:`Outcome` (each gets a new list).
_NEW_LIST = type("NewList", (), {"__repr__": lambda self: "<a new list>"})()

_COST_NOT_RESOLVED = "the cost was not certified at K = {K}: {detail}"
_RESIDUAL_CONVERGED = "{method}: Euler-Poisson residual {ep_rel:.2g} relative (|E|max {ep_max:.3g}) at K = {K}"


@dataclass(frozen=True, eq=False, init=False)
class Outcome:
    """Everything one torque-change solve found, whichever kernel and certificate ran it.

    Attributes
    ----------
    status : Status
    message : str
    K : int
        Basis size of the returned solution.
    cost : float
        Cost by the kernel's quadrature, N²·m²/s.
    iterations : int
        Newton (or collocation) iterations in total, enrichment steps included.
    history : list of float
        Per iteration: the cost (galerkin) or |E|max at the collocation points.
    B : ndarray (2, 2)
        Viscosity of the solution, N·m·s/rad (at the Gomi–Osu fixed point where that applies).
    viscosity_iterations : int
    viscosity_change : float
        Last change of B, N·m·s/rad.
    certificate : {"cost", "residual"}
    cost_change : float
        ``"cost"``: relative change of the cost on enriching the basis (NaN if not measured).
    ep_max, ep_rel : float
        ``"residual"``: |E|max (N²·m²/(s²·rad)) and its relative size (NaN if not measured).
    ep_segments : list of (float, float)
    solution : SpectralSolution or None
        The unknowns and their layout (piecewise kernel); None from the stacked kernel.
    coeffs : ndarray (K+1, 2) or None
        Jacobi coefficients (stacked kernel).
    trajectory : Trajectory or None
    """

    status: Status
    message: str
    K: int
    cost: float
    iterations: int
    B: np.ndarray
    viscosity_iterations: int = 0
    viscosity_change: float = 0.0
    certificate: str = "cost"
    cost_change: float = math.nan
    ep_max: float = math.nan
    ep_rel: float = math.nan
    ep_segments: list = field(default_factory=list)
    history: list = field(default_factory=list)
    solution: object = None
    coeffs: np.ndarray | None = None
    trajectory: object = None

    def __init__(
        self,
        status: Status,
        message: str,
        K: int,
        cost: float,
        iterations: int,
        B: np.ndarray,
        viscosity_iterations: int = 0,
        viscosity_change: float = 0.0,
        certificate: str = "cost",
        cost_change: float = math.nan,
        ep_max: float = math.nan,
        ep_rel: float = math.nan,
        ep_segments: list = _NEW_LIST,
        history: list = _NEW_LIST,
        solution: object = None,
        coeffs: np.ndarray | None = None,
        trajectory: object = None,
    ):
        # the dataclass __init__ of a frozen class sets the 17 fields one by one through
        # object.__setattr__ (3.5 µs; the core makes one per movement): stored at once here, the
        # same fields, defaults and new lists (tests/test_point_to_point.py checks them against the fields)
        self.__dict__.update(
            status=status,
            message=message,
            K=K,
            cost=cost,
            iterations=iterations,
            B=B,
            viscosity_iterations=viscosity_iterations,
            viscosity_change=viscosity_change,
            certificate=certificate,
            cost_change=cost_change,
            ep_max=ep_max,
            ep_rel=ep_rel,
            ep_segments=[] if ep_segments is _NEW_LIST else ep_segments,
            history=[] if history is _NEW_LIST else history,
            solution=solution,
            coeffs=coeffs,
            trajectory=trajectory,
        )

    @property
    def converged(self) -> bool:
        return self.status.converged

    @property
    def layout(self):
        return self.solution.layout


def judge(
    opts,
    *,
    newton_ok: bool,
    viscosity_ok: bool,
    detail: str,
    K: int,
    certificate: str,
    cost_change: float = math.nan,
    ep_max: float = math.nan,
    ep_rel: float = math.nan,
    viscosity_iterations: int = 0,
    viscosity_change: float = 0.0,
    minimum: str = "",
) -> tuple:
    """(Status, message) of a torque-change solve: the one place where a status is decided.

    In order: the inner iteration failed; the Gomi–Osu fixed point was not
    reached; the certificate was not met (the cost changed by more than
    ``cost_tol`` on enriching the basis, or the Euler–Poisson residual exceeds
    ``ep_tol``); the solution is a stationary point that is not a minimum
    (``minimum``: why, see :func:`armtraj._solvers.core.minimum_check`; empty
    when it is one); else converged. A search that skips the certificate
    (``certify=False``, NaN certificate values) never counts as converged.
    """
    cost_cert = certificate == "cost"
    if not newton_ok:
        status = Status.NOT_CONVERGED
    elif not viscosity_ok:
        status = Status.VISCOSITY_NOT_CONVERGED
    elif cost_cert and not cost_change <= opts.cost_tol:
        status = Status.COST_NOT_CERTIFIED
        if math.isnan(cost_change):
            return status, _COST_NOT_RESOLVED.format(K=K, detail=detail)
    elif not cost_cert and not ep_rel <= opts.ep_tol:
        status = Status.RESIDUAL_TOO_LARGE
    elif minimum:
        status = Status.NOT_A_MINIMUM
    elif cost_cert:
        status = Status.CONVERGED
    else:
        return Status.CONVERGED, _RESIDUAL_CONVERGED.format(method=opts.method, ep_rel=ep_rel, ep_max=ep_max, K=K)
    # each template filled with what it names (the core judges every movement)
    if status is Status.CONVERGED or status is Status.NOT_CONVERGED:
        if cost_cert:
            where = f"(relative cost change {cost_change:.3g} on enriching the basis, K = {K})"
        else:
            where = f"(|E|max {ep_max:.3g}, relative {ep_rel:.3g}, K = {K})"
        return status, MESSAGES[status].format(method=opts.method, detail=detail, where=where)
    return status, MESSAGES[status].format(
        method=opts.method,
        detail=detail,
        K=K,
        cost_change=cost_change,
        cost_tol=opts.cost_tol,
        ep_max=ep_max,
        ep_rel=ep_rel,
        ep_tol=opts.ep_tol,
        viscosity_iterations=viscosity_iterations,
        viscosity_change=viscosity_change,
        minimum=minimum,
    )
