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


def spd_solve_dot_form(H, g):
    """-H⁻¹g by the kernels' scaled Cholesky solve in its textbook (dot-product) order, plain Python:
    the reference the compiled (right-looking) factorizations must equal bit for bit; None if H is
    not positive definite."""
    N = len(g)
    d = [np.sqrt(max(H[a, a], 1e-300)) for a in range(N)]
    A = [[H[a, b] / d[a] / d[b] for b in range(N)] for a in range(N)]
    L = [[0.0] * N for _ in range(N)]
    for j in range(N):
        s = A[j][j]
        for k in range(j):
            s -= L[j][k] * L[j][k]
        if not s > 0.0:
            return None
        L[j][j] = float(np.sqrt(s))
        for i in range(j + 1, N):
            t = A[i][j]
            for k in range(j):
                t -= L[i][k] * L[j][k]
            L[i][j] = t / L[j][j]
    y = [0.0] * N
    for a in range(N):
        t = g[a] / d[a]
        for k in range(a):
            t -= L[a][k] * y[k]
        y[a] = t / L[a][a]
    for a in range(N - 1, -1, -1):
        t = y[a]
        for k in range(a + 1, N):
            t -= L[k][a] * y[k]
        y[a] = t / L[a][a]
    return np.array([-y[a] / d[a] for a in range(N)])
