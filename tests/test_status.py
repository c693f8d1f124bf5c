"""The status module: Outcome's own __init__ is the dataclass's, and judge gives the statuses and messages it did."""

import dataclasses
import inspect
import itertools
import math

import numpy as np
import pytest

import armtraj
from armtraj._solvers.options import resolve_options
from armtraj._solvers.status import MESSAGES, Outcome, Status, judge


def test_outcome_init_takes_the_fields_with_their_defaults():
    params = list(inspect.signature(Outcome.__init__).parameters.values())[1:]
    fields = dataclasses.fields(Outcome)
    assert [p.name for p in params] == [f.name for f in fields]
    assert all(p.kind is p.POSITIONAL_OR_KEYWORD for p in params)
    for p, f in zip(params, fields):
        if f.default_factory is not dataclasses.MISSING:
            assert f.default_factory is list
        elif f.default is dataclasses.MISSING:
            assert p.default is p.empty, f.name
        else:
            assert p.default is f.default or (math.isnan(p.default) and math.isnan(f.default)), f.name
    a = Outcome(Status.CONVERGED, "m", 12, 1.5, 3, np.zeros((2, 2)))
    b = Outcome(status=Status.CONVERGED, message="m", K=12, cost=1.5, iterations=3, B=np.zeros((2, 2)))
    assert a.history == a.ep_segments == [] and a.history is not b.history and a.history is not a.ep_segments
    assert list(vars(a)) == [f.name for f in fields]
    assert a.converged and a.viscosity_iterations == 0 and a.certificate == "cost" and math.isnan(a.cost_change)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.K = 3
    c = dataclasses.replace(a, status=Status.NOT_A_MINIMUM, message="x")
    assert c.K == 12 and c.history is a.history and not c.converged
    with pytest.raises(TypeError):
        Outcome(Status.CONVERGED, "m", 12, 1.5, 3)


def _judge_before(
    opts,
    *,
    newton_ok,
    viscosity_ok,
    detail,
    K,
    certificate,
    cost_change=math.nan,
    ep_max=math.nan,
    ep_rel=math.nan,
    viscosity_iterations=0,
    viscosity_change=0.0,
    minimum="",
):
    """judge as it was written before it filled each template with its own fields only."""
    cost_cert = certificate == "cost"
    if cost_cert:
        where = f"(relative cost change {cost_change:.3g} on enriching the basis, K = {K})"
    else:
        where = f"(|E|max {ep_max:.3g}, relative {ep_rel:.3g}, K = {K})"
    fill = dict(
        method=opts.method,
        detail=detail,
        where=where,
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
    if not newton_ok:
        status = Status.NOT_CONVERGED
    elif not viscosity_ok:
        status = Status.VISCOSITY_NOT_CONVERGED
    elif cost_cert and not cost_change <= opts.cost_tol:
        status = Status.COST_NOT_CERTIFIED
        if math.isnan(cost_change):
            return status, "the cost was not certified at K = {K}: {detail}".format(**fill)
    elif not cost_cert and not ep_rel <= opts.ep_tol:
        status = Status.RESIDUAL_TOO_LARGE
    elif minimum:
        status = Status.NOT_A_MINIMUM
    elif cost_cert:
        status = Status.CONVERGED
    else:
        return Status.CONVERGED, (
            "{method}: Euler-Poisson residual {ep_rel:.2g} relative (|E|max {ep_max:.3g}) at K = {K}"
        ).format(**fill)
    return status, MESSAGES[status].format(**fill)


def test_judge_gives_what_it_gave():
    seen = set()
    for method in ("galerkin", "newton"):
        opts = resolve_options(armtraj.SolverOptions(method=method, certificate="residual"), None, None)
        cost_opts = resolve_options(armtraj.SolverOptions(cost_tol=1e-7), None, None)
        for o, newton_ok, v_ok, cert, change, rel, minimum in itertools.product(
            (opts, cost_opts),
            (True, False),
            (True, False),
            ("cost", "residual"),
            (math.nan, 1e-12, 1e-3),
            (math.nan, 1e-9, 1e-2),
            ("", "its cost 2 is above 1"),
        ):
            kw = dict(
                newton_ok=newton_ok,
                viscosity_ok=v_ok,
                detail="Newton decrement below tolerance",
                K=24,
                certificate=cert,
                cost_change=change,
                ep_max=3.5e-4,
                ep_rel=rel,
                viscosity_iterations=7,
                viscosity_change=2.5e-9,
                minimum=minimum,
            )
            got, want = judge(o, **kw), _judge_before(o, **kw)
            assert got == want and type(got[0]) is Status
            seen.add(got[0])
    assert seen == set(Status) - {Status.CLOSED_FORM, Status.TIMES_NOT_CONVERGED}
