"""Helpers shared by the tests (finite differences, workspace sampling)."""

from __future__ import annotations

import numpy as np


def central_diff(f, t, h):
    """Fourth-order central difference of f at t (f maps arrays of times to arrays)."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def random_angles(rng, n, elbow_deg=(20.0, 160.0), shoulder_deg=(-30.0, 120.0)):
    """n random joint configurations (rad) with the elbow inside the human range."""
    th1 = np.radians(rng.uniform(*shoulder_deg, n))
    th2 = np.radians(rng.uniform(*elbow_deg, n))
    return np.stack([th1, th2], axis=-1)


def smooth_joint_path(rng, n_terms=3):
    """A smooth random joint trajectory and its first three derivatives, as functions of t."""
    amp = rng.normal(0, 0.3, (n_terms, 2))
    freq = rng.uniform(0.5, 3.0, (n_terms, 2))
    phase = rng.uniform(0, 2 * np.pi, (n_terms, 2))
    base = np.array([0.6, 1.4])

    def deriv(t, n):
        t = np.asarray(t, float)[..., None, None]
        w = 2 * np.pi * freq
        val = amp * w**n * np.sin(w * t + phase + n * np.pi / 2)
        out = val.sum(axis=-2)
        return out + (base if n == 0 else 0.0)

    return deriv
