r"""Symbolic derivation (SymPy) of the torque rate and the Euler–Poisson equations.

This module is run by developers, never at import or solve time: it derives
the expressions below for the arm of Eq. (7) of Wada et al. (2001) with
symbolic parameters (masses, lengths, inertias, viscosity, gravity) and writes
them to ``armtraj/_basis/_generated/euler_poisson.py``, which is committed.
``tests/test_symbolic.py`` re-derives and checks that the committed file is
what this module produces.

The expressions of the Newton iteration (``taudot``, ``taudot_grad``,
``taudot_hess``, ``galerkin_point``) and two of the collocation methods'
(``ep_terms``, ``ep_affine``) are written as Numba-compiled loops over the
points (``math.cos`` for ``numpy.cos``; the same common subexpressions in the
same order, so the results are those of the NumPy form to the last bit)
behind thin wrappers with the NumPy functions' signatures; ``ep_jac`` stays
vectorised NumPy (see :data:`COLLOCATION`).
Each compiled loop is one ``@numba.njit(cache=True)`` function called with
one signature only (float64 C arrays, :data:`SIGNATURE`), so it is compiled
once per install and loaded from Numba's cache afterwards (next to the module,
or in the user's cache directory when the package directory is not
writable); :func:`compile_all` compiles (or loads) every loop at once, and
:func:`kernels_cached` tells whether that will be quick.

Regenerate with ``python -m armtraj._basis.symbolic``.

Notation: ``q[j][n]`` is the n-th time derivative of joint angle ``j``. The
total time derivative of an expression in the ``q`` is
:math:`D f = \sum_{j,n} \partial f/\partial q_{j,n}\; q_{j,n+1}`.

Derived quantities
------------------
* :math:`\dot\tau_i`, its gradient and Hessian with respect to the eight
  variables :math:`(\theta, \dot\theta, \ddot\theta, \dddot\theta)`
  (for the Galerkin–Newton method);
* the Euler–Poisson expressions of Eq. (11) with :math:`F = \sum_i \dot\tau_i^2`,

  .. math::
      E_i = \frac{\partial F}{\partial\theta_i} - D\frac{\partial F}{\partial\dot\theta_i}
            + D^2\frac{\partial F}{\partial\ddot\theta_i} - D^3\frac{\partial F}{\partial\theta_i^{(3)}},

  each of the four terms separately (their magnitudes give the scale of the
  relative residual);
* the decomposition :math:`E = A_4\theta^{(4)} + A_5\theta^{(5)} + A_6\theta^{(6)} + R`
  (``E`` is affine in the 4th–6th derivatives; ``A_n`` and ``R`` depend on
  derivatives up to the 3rd), used by the ``wada2001`` iteration;
* :math:`\partial E_i/\partial\theta_j^{(n)}` for n = 0..6, used by the
  collocation Newton method.
"""

from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp

PARAMS = ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2", "B11", "B12", "B21", "B22", "g")
MAX_ORDER = 6
OUTPUT = Path(__file__).with_name("_generated") / "euler_poisson.py"


def _symbols():
    p = sp.symbols(" ".join(PARAMS), real=True)
    q = [[sp.Symbol(f"q{j}_{n}", real=True) for n in range(MAX_ORDER + 2)] for j in range(2)]
    return dict(zip(PARAMS, p)), q


def _D(expr, q, times=1):
    for _ in range(times):
        expr = sum(
            sp.diff(expr, q[j][n]) * q[j][n + 1] for j in range(2) for n in range(MAX_ORDER + 1) if expr.has(q[j][n])
        )
    return expr


def derive():
    """Return a dict of named lists of SymPy expressions (flattened, row-major)."""
    P, q = _symbols()
    M1, M2, L1, L2, S1, S2, I1, I2 = (P[k] for k in PARAMS[:8])
    B11, B12, B21, B22, g = (P[k] for k in PARAMS[8:])
    th1, th2 = q[0][0], q[1][0]
    w1, w2 = q[0][1], q[1][1]
    a1, a2 = q[0][2], q[1][2]
    # Eq. (7) of Wada et al. 2001.
    tau1 = (
        (I1 + I2 + 2 * M2 * L1 * S2 * sp.cos(th2) + M2 * L1**2) * a1
        + (I2 + M2 * L1 * S2 * sp.cos(th2)) * a2
        - M2 * L1 * S2 * (2 * w1 + w2) * w2 * sp.sin(th2)
        + B11 * w1
        + B12 * w2
        + g * ((M1 * S1 + M2 * L1) * sp.sin(th1) + M2 * S2 * sp.sin(th1 + th2))
    )
    tau2 = (
        (I2 + M2 * L1 * S2 * sp.cos(th2)) * a1
        + I2 * a2
        + M2 * L1 * S2 * w1**2 * sp.sin(th2)
        + B22 * w2
        + B21 * w1
        + g * M2 * S2 * sp.sin(th1 + th2)
    )
    taudot = [_D(tau1, q), _D(tau2, q)]
    x8 = [q[j][n] for n in range(4) for j in range(2)]  # (th1, th2, w1, w2, a1, a2, j1, j2)
    grad = [[sp.diff(td, v) for v in x8] for td in taudot]
    hess = [[[sp.diff(gr, v) for v in x8] for gr in row] for row in grad]

    F = taudot[0] ** 2 + taudot[1] ** 2
    terms = []
    for i in range(2):
        terms.append([_D(sp.diff(F, q[i][n]), q, n) for n in range(4)])
    E = [t[0] - t[1] + t[2] - t[3] for t in terms]
    high = {q[j][n]: 0 for j in range(2) for n in (4, 5, 6)}
    A = [[[sp.diff(E[i], q[j][n]) for j in range(2)] for i in range(2)] for n in (4, 5, 6)]
    R = [E[i].subs(high) for i in range(2)]
    dE = [[[sp.diff(E[i], q[j][n]) for j in range(2)] for i in range(2)] for n in range(MAX_ORDER + 1)]
    xs, ys = zip(*galerkin_point_entries())
    point = [sum(grad[i][x] * grad[i][y] + taudot[i] * hess[i][x][y] for i in range(2)) for x, y in zip(xs, ys)]
    return {
        "taudot": taudot,
        "taudot_grad": [e for row in grad for e in row],
        "taudot_hess": [e for m in hess for row in m for e in row],
        "ep_terms": [e for t in terms for e in t],
        "ep_affine": [e for m in A for row in m for e in row] + R,
        "ep_jac": [e for m in dE for row in m for e in row],
        "galerkin_point": list(taudot) + [e for row in grad for e in row] + point,
    }


def galerkin_point_entries() -> list:
    """The (x, y) entries of the symmetric 8 x 8 point matrix that the stacked Hessian assembly needs.

    x = 2n + j indexes the n-th derivative of joint j as in ``taudot_grad``. First the pairs
    n <= m of joint 0, then those of joint 1 (the diagonal blocks), then every (n of joint 0,
    m of joint 1) (the block that couples the joints).
    """
    pairs = [(n, m) for n in range(4) for m in range(n, 4)]
    return (
        [(2 * n, 2 * m) for n, m in pairs]
        + [(2 * n + 1, 2 * m + 1) for n, m in pairs]
        + [(2 * n, 2 * m + 1) for n in range(4) for m in range(4)]
    )


_SHAPES = {
    "taudot": ("(2,)", "d tau_i / dt, N·m/s"),
    "taudot_grad": ("(2, 8)", "d(dtau_i/dt)/dx_k with x = (th1, th2, th1', th2', th1'', th2'', th1''', th2''')"),
    "taudot_hess": ("(2, 8, 8)", "second derivatives of dtau_i/dt with respect to x"),
    "ep_terms": ("(2, 4)", "the four terms of E_i: dF/dth_i, D dF/dth_i', D^2 dF/dth_i'', D^3 dF/dth_i'''"),
    "ep_affine": ("(3*2*2 + 2,)", "A4, A5, A6 (each 2x2, row i = equation, column j = joint) then R (2)"),
    "ep_jac": ("(7, 2, 2)", "dE_i/d theta_j^(n), n = 0..6"),
    "galerkin_point": (
        "(54,)",
        "dtau_i/dt (2), its gradient d(dtau_i/dt)/dx_k (2 x 8), then the entries\n"
        "    GALERKIN_POINT_XY of the point matrix sum_i (grad_i grad_i^T + dtau_i/dt hess_i)",
    ),
}

#: The expression sets compiled as loops over points (the rest stay vectorised NumPy).
COMPILED = ("taudot", "taudot_grad", "taudot_hess", "ep_terms", "ep_affine", "galerkin_point")

#: The compiled sets of the collocation methods, the residual certificate and the papers' baselines
#: (not of a default solve): :data:`COLLOCATION_LOOPS` of the generated module, which
#: :func:`armtraj._solvers.kernels.compile_all` has another process compile. ``ep_jac`` stays NumPy:
#: as a loop it took 19-25 s of first compile alone (about 15 ms a generated line, with or
#: without LLVM's optimizations), for a tenth of the time the other two save.
COLLOCATION = ("ep_terms", "ep_affine")

_ORDER_NEEDED = {
    "taudot": 3,
    "taudot_grad": 3,
    "taudot_hess": 3,
    "ep_terms": 6,
    "ep_affine": 3,
    "ep_jac": 6,
    "galerkin_point": 3,
}


def _emit_function(name, exprs, printer):
    P, q = _symbols()
    order = _ORDER_NEEDED[name]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic")
    shape, doc = _SHAPES[name]
    lines = [
        f"def {name}(p, q):",
        f'    """{doc}.',
        "",
        f"    ``p``: the parameters {', '.join(PARAMS)}; ``q``: array (>= {order + 1}, 2, ...) of",
        f"    joint-angle derivatives q[n, j]. Returns an array of shape {shape} + q.shape[2:].",
        '    """',
    ]
    lines.append(f"    {', '.join(PARAMS)} = p")
    used = (
        set().union(*(e.free_symbols for e in reduced)) | set().union(*(e.free_symbols for _, e in replacements))
        if replacements
        else set().union(*(e.free_symbols for e in reduced))
    )
    for n in range(order + 1):
        for j in range(2):
            if q[j][n] in used:
                lines.append(f"    {q[j][n].name} = q[{n}, {j}]")
    for sym, e in replacements:
        lines.append(f"    {sym} = {printer.doprint(e)}")
    lines.append(f"    out = np.empty(({len(reduced)},) + np.shape(q)[2:])")
    for k, e in enumerate(reduced):
        lines.append(f"    out[{k}] = {printer.doprint(e)}")
    reshape = {
        "taudot": "(2,)",
        "taudot_grad": "(2, 8)",
        "taudot_hess": "(2, 8, 8)",
        "ep_terms": "(2, 4)",
        "ep_affine": f"({len(reduced)},)",
        "ep_jac": "(7, 2, 2)",
        "galerkin_point": "(54,)",
    }[name]
    lines.append(f"    return out.reshape({reshape} + np.shape(q)[2:])")
    return "\n".join(lines)


def _emit_compiled(name, exprs, printer):
    """A Numba loop kernel ``{name}_loop(P, q, out)`` and the wrapper ``{name}(p, q)``.

    ``P`` (R, 13): one parameter row per leading point index r; ``q`` (order+1, 2, R, M);
    ``out`` (n_out, R, M).
    """
    P, q = _symbols()
    order = _ORDER_NEEDED[name]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic")
    shape, doc = _SHAPES[name]
    lines = ["@numba.njit(cache=True, nogil=True)", f"def {name}_loop(P, q, out):", "    for r in range(q.shape[2]):"]
    lines += [f"        {n} = P[r, {k}]" for k, n in enumerate(PARAMS)]
    lines.append("        for m in range(q.shape[3]):")
    used = set().union(*(e.free_symbols for e in reduced))
    if replacements:
        used |= set().union(*(e.free_symbols for _, e in replacements))
    for n in range(order + 1):
        for j in range(2):
            if q[j][n] in used:
                lines.append(f"            {q[j][n].name} = q[{n}, {j}, r, m]")
    for sym, e in replacements:
        lines.append(f"            {sym} = {printer.doprint(e)}")
    for k, e in enumerate(reduced):
        lines.append(f"            out[{k}, r, m] = {printer.doprint(e)}")
    reshape = {
        "taudot": "(2,)",
        "taudot_grad": "(2, 8)",
        "taudot_hess": "(2, 8, 8)",
        "ep_terms": "(2, 4)",
        "ep_affine": f"({len(reduced)},)",
        "ep_jac": "(7, 2, 2)",
        "galerkin_point": "(54,)",
    }[name]
    lines += [
        "",
        "",
        f"def {name}(p, q):",
        f'    """{doc}.',
        "",
        f"    ``p``: the parameters {', '.join(PARAMS)} (numbers, or (R, 1) columns: one value per",
        f"    index of q's third axis); ``q``: array (>= {order + 1}, 2, ...) of joint-angle derivatives",
        f"    q[n, j]. Returns an array of shape {shape} + q.shape[2:] (compiled: {name}_loop).",
        '    """',
        f"    return _call({name}_loop, {len(reduced)}, {order + 1}, p, q).reshape({reshape} + np.shape(q)[2:])",
    ]
    return "\n".join(lines)


_CALL = '''#: The one signature of every compiled loop: parameters (R, 13), q (n, 2, R, M), out (n_out, R, M).
SIGNATURE = "void(float64[:, ::1], float64[:, :, :, ::1], float64[:, :, ::1])"


def compile_all(loops=None) -> None:
    """Compile every loop of ``loops`` (default :data:`LOOPS`) for :data:`SIGNATURE` (or load it from
    Numba's cache); a no-op under ``NUMBA_DISABLE_JIT=1``, where the loops are plain Python."""
    for loop in LOOPS if loops is None else loops:
        if hasattr(loop, "compile"):
            loop.compile(SIGNATURE)


def kernels_cached() -> bool | None:
    """True when every loop is compiled in this process or has an entry in Numba's cache
    (loading it is then quick), False when some must be compiled; None if Numba does not say."""
    try:
        return all(loop.signatures or bool(loop._cache._cache_file._load_index()) for loop in LOOPS)
    except AttributeError:   # a Numba without these internals, or NUMBA_DISABLE_JIT=1
        return None


def _call(loop, n_out, n_ord, p, q):
    """Run a compiled loop on q (>= n_ord, 2, ...) with parameters p; returns (n_out, R, M).

    A parameter given as an (R, 1) column varies along q's third axis (one row per movement of a
    stacked batch); all others are numbers. The points are the remaining axes, flattened.
    """
    q = np.asarray(q, dtype=float)
    rest = q.shape[2:]
    cols = [np.asarray(v, dtype=float) for v in p]
    R = rest[0] if rest and any(c.ndim for c in cols) else 1
    n_pts = 1
    for d in rest:
        n_pts *= d
    P = np.empty((R, len(cols)))
    for k, c in enumerate(cols):
        P[:, k] = c.reshape(-1) if c.ndim else c
    q4 = np.ascontiguousarray(q[:n_ord].reshape(n_ord, 2, R, n_pts // R))
    out = np.empty((n_out, R, n_pts // R))
    loop(P, q4, out)
    return out
'''


def generate() -> str:
    """Derive everything and return the source text of the generated module."""
    from sympy.printing.numpy import NumPyPrinter
    from sympy.printing.pycode import PythonCodePrinter

    printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    scalar = PythonCodePrinter({"fully_qualified_modules": True})
    derived = derive()
    header = (
        '"""Generated by armtraj._basis.symbolic from Eq. (7) of Wada et al. 2001. Do not edit.\n\n'
        "Regenerate with ``python -m armtraj._basis.symbolic``; tests/test_symbolic.py checks that\n"
        'this file matches a fresh derivation.\n"""\n\nimport math\n\nimport numba\nimport numpy\n'
        "import numpy as np\n\n"
        f"GALERKIN_POINT_XY = {tuple(galerkin_point_entries())!r}\n\n" + _CALL + "\n\n"
    )
    body = "\n\n\n".join(
        _emit_compiled(name, exprs, scalar) if name in COMPILED else _emit_function(name, exprs, printer)
        for name, exprs in derived.items()
    )
    newton = ", ".join(f"{name}_loop" for name in derived if name in COMPILED and name not in COLLOCATION)
    collocation = ", ".join(f"{name}_loop" for name in derived if name in COLLOCATION)
    return (
        header
        + body
        + (
            "\n\n\n#: The loops of the Galerkin-Newton iteration (every torque-change solve).\n"
            f"NEWTON_LOOPS = ({newton})\n"
            "#: The loops of the collocation methods, the residual certificate and the baselines.\n"
            f"COLLOCATION_LOOPS = ({collocation},)\n"
            "LOOPS = NEWTON_LOOPS + COLLOCATION_LOOPS\n"
        )
    )


def main(argv=None) -> int:
    src = generate()
    OUTPUT.parent.mkdir(exist_ok=True)
    OUTPUT.write_text(src)
    print(f"wrote {OUTPUT} ({len(src.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
