"""Robustness across the workspace (benchmarks/sweep_robustness.py).

The default run takes a small sample; ``pytest -m slow`` runs the full 500.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sweep_robustness  # noqa: E402

FAILURES = {"not-converged", "residual-too-large", "viscosity-not-converged", "cost-not-certified"}


def _check(out, min_share):
    rows = out["rows"]
    for r in rows:
        if r["converged"] and out["summary"]["certificate"] == "cost":
            assert r["status"] == "converged" and r["cost_change"] <= 1e-9, r
            # the cost agrees with the residual-certified solve's
            assert r["cost_rel_diff"] is None or r["cost_rel_diff"] <= 2e-9, r
        elif r["converged"]:
            assert r["status"] == "converged" and r["ep_residual_rel"] <= 1e-6, r
        else:
            assert r["status"] in FAILURES, r
    share = sum(r["converged"] for r in rows) / len(rows)
    assert share >= min_share, out["summary"]


def test_sweep_sample():
    _check(sweep_robustness.run(n=24, seed=7), min_share=1.0)


def test_sweep_sample_cost_certificate():
    _check(sweep_robustness.run(n=24, seed=11, certificate="cost"), min_share=1.0)


@pytest.mark.slow
def test_sweep_full():
    _check(sweep_robustness.run(n=500, seed=0), min_share=0.99)


@pytest.mark.slow
def test_sweep_full_cost_certificate():
    _check(sweep_robustness.run(n=500, seed=0, certificate="cost"), min_share=0.99)
