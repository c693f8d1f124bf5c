"""The import rule: armtraj's layers import only downwards, without cycles or lazy own imports.

Every ``.py`` file under ``armtraj/`` (except the generated code in ``armtraj/_basis/_generated/``)
is parsed with :mod:`ast` (nothing is imported or executed) and four rules are checked:

(a) **layers** – a module imports only the layers :data:`ALLOWED` lets it import, and inside
    ``armtraj._solvers`` only groups lower in :data:`SOLVERS_ORDER` (or its own group). Imports
    at any depth count here, including imports inside functions;
(b) **cycles** – there is no import cycle among armtraj's modules, counting module-level imports
    (anything executed when the module is imported: top level, ``if``/``try``/``with`` blocks,
    class bodies);
(c) **lazy** – no armtraj module is imported inside a function or method (lazy imports are for
    optional third-party dependencies only);
(d) **face** – no module other than ``armtraj/__init__.py`` imports the package face
    (``import armtraj``, or ``from armtraj import X`` where ``X`` is not a submodule).

Import targets: ``import armtraj.x.y`` is an edge to ``armtraj.x.y``; ``from armtraj.x import y``
is an edge to ``armtraj.x.y`` if that is a module, else to ``armtraj.x``; relative imports are
resolved against the importing module's package; ``importlib.import_module("armtraj...")`` and
``__import__("armtraj...")`` with a literal name count as imports too. A package's
``__init__.py`` is its own module. The checker is plain functions (:func:`load_tree` /
:func:`modules_from_sources` → :func:`collect_imports` → :func:`check`) so that
:func:`test_checker_reports_every_rule` can prove on in-memory sources that it fails.
"""

from __future__ import annotations

import ast
import os
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = "armtraj"
SKIP_DIRS = ("armtraj/_basis/_generated/",)

# ---------------------------------------------------------------------------------------------
# The layer table. A layer is named by its group; a group may always import itself.
# ---------------------------------------------------------------------------------------------

FACE = "armtraj"  # armtraj/__init__.py, the curated public API
_BELOW_TRAJECTORY = {"_model", "_basis", "_errors", "_validate"}
_BELOW_SOLVERS = {"_trajectory", "_model", "_basis", "_errors", "_validate", "_parallel", "_version"}
_BELOW_IO = {"_trajectory", "_model", "_basis", "_errors", "_validate", "_version"}
_ALL = {
    "_errors",
    "_version",
    "_validate",
    "_parallel",
    "_model",
    "_basis",
    "_trajectory",
    "_solvers",
    "analysis",
    "baselines",
    "io",
    "plotting",
    "reproduce",
    "cli",
    "data",
}

ALLOWED: dict[str, set[str]] = {
    "_errors": set(),
    "_version": set(),
    "_validate": {"_errors"},
    "_parallel": {"_errors"},
    # the example files of the docs (package data) and their accessor: only the error types
    "data": {"_errors"},
    "_model": {"_errors", "_validate"},
    "_basis": {"_errors", "_validate"},
    "_trajectory": set(_BELOW_TRAJECTORY),
    "_solvers": set(_BELOW_SOLVERS),
    "analysis": {"_solvers"} | _BELOW_SOLVERS,
    "baselines": {"_solvers"} | _BELOW_SOLVERS,
    "io": set(_BELOW_IO),
    "plotting": {"io"} | _BELOW_IO,
    "reproduce": _ALL - {"cli"},
    "cli": set(_ALL),
    # python -m armtraj: runs the command line and nothing else
    "__main__": {"cli"},
    FACE: _ALL - {"cli"},
}
# Importing the face itself is rule (d)'s business, not the layer table's.

# Inside armtraj._solvers: (group, rank). A module may import its own group and lower ranks only.
SOLVERS_ORDER: dict[str, tuple[str, int]] = {
    "options": ("options/status/problem", 0),
    "status": ("options/status/problem", 0),
    "problem": ("options/status/problem", 0),
    # the pandas bridge and reprs every result class delegates to; imports nothing of _solvers
    "frames": ("frames", 0),
    "kernels": ("kernels", 1),
    "core": ("core", 2),
    "plan": ("plan", 3),
    "point_to_point": ("point_to_point", 4),
    "batch": ("batch", 5),
    "via": ("via", 5),
}

RULES = {
    "a": "layers: imports a layer it may not import",
    "b": "cycles: module-level import cycle",
    "c": "lazy: armtraj module imported inside a function",
    "d": "face: imports the package face armtraj",
}


def layer_of(module: str) -> str | None:
    """The layer group of an armtraj module name (``None`` if it is in no layer)."""
    if module == PACKAGE:
        return FACE
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    return parts[1] if parts[1] in ALLOWED else None


def solvers_group(module: str) -> tuple[str, int] | None:
    """(group, rank) of a module inside armtraj._solvers, ``None`` if it is not in SOLVERS_ORDER."""
    parts = module.split(".")
    if parts[:2] != [PACKAGE, "_solvers"] or len(parts) < 3:
        return None
    return SOLVERS_ORDER.get(parts[2])


# ---------------------------------------------------------------------------------------------
# Collecting imports
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Module:
    name: str  # armtraj._solvers.core
    path: str  # armtraj/_solvers/core.py (relative to the repository root)
    source: str
    is_package: bool  # an __init__.py


@dataclass(frozen=True)
class Import:
    source: str  # importing module
    path: str
    line: int
    target: str  # imported armtraj module (after resolution)
    in_function: bool
    face: bool  # imports the package face (import armtraj / from armtraj import non-module)
    text: str  # the statement, for messages


def module_name(path: str) -> tuple[str, bool]:
    """A path under armtraj/ -> (dotted module name, is a package):
    x/y.py -> (armtraj.x.y, False), x/__init__.py -> (armtraj.x, True)."""
    parts = path[:-3].split("/")
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def modules_from_sources(sources: dict[str, str]) -> dict[str, Module]:
    """Modules from {relative path: source text}, e.g. ``{"armtraj/_errors.py": "..."}``."""
    out = {}
    for path, src in sources.items():
        name, is_pkg = module_name(path)
        out[name] = Module(name, path, src, is_pkg)
    return out


def load_tree(root: str = ROOT) -> tuple[dict[str, Module], set[str]]:
    """The parsed modules under armtraj/ and the names of all modules there (including skipped ones)."""
    sources, known = {}, set()
    for dirpath, dirnames, filenames in os.walk(os.path.join(root, PACKAGE)):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
        for fn in sorted(filenames):
            if not fn.endswith(".py"):
                continue
            rel = os.path.relpath(os.path.join(dirpath, fn), root).replace(os.sep, "/")
            known.add(module_name(rel)[0])
            if rel.startswith(SKIP_DIRS):
                continue
            with open(os.path.join(root, rel), encoding="utf-8") as f:
                sources[rel] = f.read()
    return modules_from_sources(sources), known


def _is_own(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def _resolve_relative(mod: Module, level: int, name: str | None) -> str:
    pkg = mod.name if mod.is_package else mod.name.rpartition(".")[0]
    parts = pkg.split(".")
    if level > 1:
        parts = parts[: len(parts) - (level - 1)]
    base = ".".join(parts)
    return f"{base}.{name}" if name else base


class _Collector(ast.NodeVisitor):
    def __init__(self, mod: Module, known: set[str]):
        self.mod, self.known, self.depth, self.found = mod, known, 0, []
        self.lines = mod.source.splitlines()

    def _add(self, node, target: str, face: bool):
        text = self.lines[node.lineno - 1].strip() if node.lineno <= len(self.lines) else ""
        self.found.append(Import(self.mod.name, self.mod.path, node.lineno, target, self.depth > 0, face, text))

    def _function(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node: ast.Import):
        for alias in node.names:
            if _is_own(alias.name):
                self._add(node, alias.name, face=alias.name == PACKAGE)

    def visit_ImportFrom(self, node: ast.ImportFrom):
        base = _resolve_relative(self.mod, node.level, node.module) if node.level else node.module
        if not base or not _is_own(base):
            return
        plain = False  # some name is not a submodule: the edge goes to `base` itself
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            if alias.name != "*" and sub in self.known:
                self._add(node, sub, face=False)
            else:
                plain = True
        if plain:
            self._add(node, base, face=base == PACKAGE)

    def visit_Call(self, node: ast.Call):
        f = node.func
        fname = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
        if (
            fname in ("import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and _is_own(node.args[0].value)
        ):
            self._add(node, node.args[0].value, face=node.args[0].value == PACKAGE)
        self.generic_visit(node)


def collect_imports(mod: Module, known: set[str]) -> list[Import]:
    """Every import of an armtraj module in ``mod``, resolved against the module names ``known``."""
    c = _Collector(mod, known)
    c.visit(ast.parse(mod.source, filename=mod.path))
    return c.found


# ---------------------------------------------------------------------------------------------
# Checking the rules
# ---------------------------------------------------------------------------------------------


def _where(imp: Import) -> str:
    return f"{imp.path}:{imp.line}"


def _layer_problem(imp: Import) -> str | None:
    """Why ``imp`` breaks the layer table (rule a), or None."""
    if imp.face:
        return None  # rule (d)
    src, dst = layer_of(imp.source), layer_of(imp.target)
    if src is None:
        return f"{imp.source} is in no layer of the table (add it to ALLOWED in tests/test_layers.py)"
    if dst is None:
        return f"imports {imp.target}, which is in no layer of the table"
    if dst == FACE:
        return None
    if src != dst and dst not in ALLOWED[src]:
        return f"{src} may not import {dst} ({imp.target})"
    if src == dst == "_solvers":
        s, t = solvers_group(imp.source), solvers_group(imp.target)
        if s is None:
            return None  # unlisted: reported in a note
        if t is None:
            return (
                f"_solvers.{s[0]} may import only lower groups of the _solvers order; {imp.target} is not in that order"
            )
        if t[0] != s[0] and t[1] >= s[1]:
            return f"_solvers.{s[0]} may not import _solvers.{t[0]} ({imp.target})"
    return None


def find_cycles(edges: dict[str, dict[str, Import]]) -> list[list[Import]]:
    """One cycle (as its list of import edges) per strongly connected component that has one."""
    index, low, on_stack, stack, sccs, counter = {}, {}, set(), [], [], [0]

    def strongconnect(v):  # Tarjan, iterative
        work = [(v, iter(sorted(edges.get(v, {}))))]
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        while work:
            node, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, {})))))
                    break
                if w in on_stack:
                    low[node] = min(low[node], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.add(w)
                        if w == node:
                            break
                    sccs.append(comp)

    for v in sorted(edges):
        if v not in index:
            strongconnect(v)

    cycles = []
    for comp in sccs:
        start = min(comp)
        if len(comp) == 1 and start not in edges.get(start, {}):
            continue
        # shortest path back to `start` inside the component (breadth first)
        prev, frontier, found = {start: None}, [start], None
        while frontier and found is None:
            nxt = []
            for u in frontier:
                for w in sorted(edges.get(u, {})):
                    if w == start:
                        found = u
                        break
                    if w in comp and w not in prev:
                        prev[w] = u
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path, u = [start], found
        while u != start:
            path.append(u)
            u = prev[u]
        path = [start] + path[1:][::-1]
        cycles.append([edges[a][b] for a, b in zip(path, path[1:] + [start])])
    return cycles


@dataclass
class Report:
    violations: dict[str, list[str]]  # rule letter -> messages "file:line: ..."
    notes: list[str]

    @property
    def ok(self) -> bool:
        return not any(self.violations.values())

    def text(self) -> str:
        out = []
        for rule, msgs in self.violations.items():
            if msgs:
                out.append(f"({rule}) {RULES[rule]} — {len(msgs)}:")
                out.extend("    " + m for m in msgs)
        if self.notes:
            out.append("notes:")
            out.extend("    " + n for n in self.notes)
        return "\n".join(out)


def check(modules: dict[str, Module], known: set[str] | None = None) -> Report:
    """Check rules (a)–(d) on ``modules``; ``known`` = all module names (defaults to ``modules``)."""
    known = set(modules) | (known or set())
    imports = [imp for name in sorted(modules) for imp in collect_imports(modules[name], known)]
    v: dict[str, list[str]] = {"a": [], "b": [], "c": [], "d": []}
    notes = []

    lazy: dict[str, list[Import]] = {}  # one message per statement for (c) and (d)
    for imp in imports:
        why = _layer_problem(imp)
        if why:
            v["a"].append(f"{_where(imp)}: {why}{'  [inside a function]' if imp.in_function else ''}")
        if imp.in_function:
            lazy.setdefault(_where(imp), []).append(imp)
        if imp.face and imp.source != PACKAGE:
            v["d"].append(f"{_where(imp)}: {imp.source} imports the package face: {imp.text}")
    for where, imps in lazy.items():
        targets = ", ".join(dict.fromkeys(i.target for i in imps))
        v["c"].append(f"{where}: {imps[0].source} imports {targets} inside a function: {imps[0].text}")
    v = {k: list(dict.fromkeys(msgs)) for k, msgs in v.items()}

    edges: dict[str, dict[str, Import]] = {}
    for imp in imports:
        if not imp.in_function:
            edges.setdefault(imp.source, {}).setdefault(imp.target, imp)
    for cyc in find_cycles(edges):
        chain = " -> ".join([e.source for e in cyc] + [cyc[0].source])
        steps = "; ".join(f"{_where(e)} imports {e.target}" for e in cyc)
        v["b"].append(f"{chain}  ({steps})")

    unlisted = sorted(m for m in modules if m.startswith(PACKAGE + "._solvers.") and solvers_group(m) is None)
    if unlisted:
        notes.append(
            "modules of armtraj._solvers outside SOLVERS_ORDER (options, status, problem < "
            "kernels < core < plan < point_to_point < batch, via): " + ", ".join(unlisted)
        )
    return Report(v, notes)


# ---------------------------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------------------------


def test_import_layers():
    """The real tree obeys the import rule (docs/architecture.md)."""
    modules, known = load_tree()
    assert PACKAGE in modules and len(modules) > 10, "armtraj/ not found or nearly empty"
    report = check(modules, known)
    if report.notes:
        print(report.text() if report.ok else "\n".join(report.notes))
    assert report.ok, "armtraj breaks its import rule (docs/architecture.md):\n" + report.text()


def test_every_top_level_module_is_in_the_layer_table():
    modules, _ = load_tree()
    missing = sorted(m.path for m in modules.values() if layer_of(m.name) is None)
    assert not missing, f"modules in no layer of tests/test_layers.py's table: {missing}"


def test_checker_reports_every_rule():
    """The checker can fail: one synthetic violation of each kind, each reported at its line."""
    sources = {
        "armtraj/__init__.py": "from armtraj._solvers.point_to_point import solve\n",
        "armtraj/_errors.py": "class InputError(ValueError):\n    pass\n",
        "armtraj/_validate.py": "from armtraj._errors import InputError\n",
        "armtraj/_model/__init__.py": "",
        # (a) _model may not import _basis (siblings)
        "armtraj/_model/arm.py": "import numpy as np\nfrom armtraj._basis.jacobi import basis\n",
        "armtraj/_basis/__init__.py": "",
        "armtraj/_basis/jacobi.py": "from armtraj._errors import InputError\n\ndef basis():\n    pass\n",
        # (a) io may not import _solvers
        "armtraj/io/__init__.py": "",
        "armtraj/io/results.py": "from armtraj._solvers import options\n",
        "armtraj/_solvers/__init__.py": "",
        # (b) options <-> status cycle (same group, so no layer violation); (a) status -> unlisted
        "armtraj/_solvers/options.py": "from armtraj._errors import InputError\nfrom . import status\n",
        "armtraj/_solvers/status.py": "import enum\nfrom armtraj._solvers.options import X\n",
        # (a) core may not import plan (internal order); (c) lazy own import
        "armtraj/_solvers/core.py": (
            "from armtraj._solvers.options import X\ndef f():\n    from armtraj._solvers.plan import Planner\n"
        ),
        "armtraj/_solvers/plan.py": "from armtraj._solvers.core import f\n",
        # (a) batch and via may not import each other
        "armtraj/_solvers/batch.py": "from armtraj._solvers.via import solve_via\n",
        "armtraj/_solvers/via.py": "import armtraj._solvers.plan\n",
        "armtraj/_solvers/point_to_point.py": "from armtraj._solvers.plan import Planner\n",
        "armtraj/_solvers/extra.py": "from armtraj._solvers.core import f\n",
        "armtraj/analysis/__init__.py": "",
        # (d) face imported; (a) analysis may not import baselines
        "armtraj/analysis/compare.py": (
            "import armtraj\nfrom armtraj import __version__\nfrom armtraj.baselines import firm\n"
        ),
        "armtraj/baselines/__init__.py": "",
        "armtraj/baselines/firm.py": (
            "class C:\n    def m(self):\n"
            "        import importlib\n"
            "        return importlib.import_module('armtraj.analysis.compare')\n"
        ),
        # (a) cli is imported by nobody but the face may not either; reproduce may not import cli
        "armtraj/cli/__init__.py": "",
        "armtraj/reproduce/__init__.py": "from armtraj.cli import main\n",
        # a module outside the table
        "armtraj/newthing.py": "",
    }
    report = check(modules_from_sources(sources))
    text = report.text()
    assert not report.ok
    a, b, c, d = (report.violations[k] for k in "abcd")

    def has(msgs, where, *words):
        return any(m.startswith(where + ":") and all(w in m for w in words) for m in msgs)

    assert has(a, "armtraj/_model/arm.py:2", "_model may not import _basis"), text
    assert has(a, "armtraj/io/results.py:1", "io may not import _solvers"), text
    assert has(a, "armtraj/_solvers/core.py:3", "core may not import _solvers.plan", "inside a function"), text
    assert has(a, "armtraj/_solvers/batch.py:1", "_solvers.batch may not import _solvers.via"), text
    assert has(a, "armtraj/analysis/compare.py:3", "analysis may not import baselines"), text
    assert has(a, "armtraj/baselines/firm.py:4", "baselines may not import analysis"), text
    assert has(a, "armtraj/reproduce/__init__.py:1", "reproduce may not import cli"), text
    assert not has(a, "armtraj/_solvers/via.py:1"), text  # via -> plan is downward
    assert not has(a, "armtraj/_solvers/point_to_point.py:1"), text
    assert not has(a, "armtraj/_solvers/extra.py:1"), text  # unlisted: a note only
    assert not has(a, "armtraj/_solvers/options.py:2"), text  # own group
    assert not has(a, "armtraj/analysis/compare.py:1"), text  # the face is rule (d)'s
    assert any("armtraj._solvers.extra" in n for n in report.notes), text
    assert not has(a, "armtraj/newthing.py:1")
    assert "armtraj/newthing.py" not in text  # imports nothing: no message

    assert any(
        "armtraj._solvers.options -> armtraj._solvers.status -> armtraj._solvers.options" in m
        and "armtraj/_solvers/options.py:2" in m
        and "armtraj/_solvers/status.py:2" in m
        for m in b
    ), text
    # core -> plan is inside a function, so core <-> plan is not a module-level cycle ...
    assert not any(
        "armtraj._solvers.core -> armtraj._solvers.plan" in m or "armtraj._solvers.plan -> armtraj._solvers.core" in m
        for m in b
    ), text
    assert len(b) == 1, text

    assert has(c, "armtraj/_solvers/core.py:3", "armtraj._solvers.plan"), text
    assert has(c, "armtraj/baselines/firm.py:4", "armtraj.analysis.compare"), text
    assert len(c) == 2, text

    assert has(d, "armtraj/analysis/compare.py:1", "import armtraj"), text
    assert has(d, "armtraj/analysis/compare.py:2", "__version__"), text
    assert not any(m.startswith("armtraj/__init__.py") for m in d), text
    assert len(d) == 2, text


def test_checker_resolution_and_cycle_edge_cases():
    sources = {
        "armtraj/__init__.py": "from armtraj import _errors\n",  # a submodule: not face
        "armtraj/_errors.py": "",
        "armtraj/_model/__init__.py": "from .arm import Arm\n",
        "armtraj/_model/arm.py": "from armtraj._model import kinematics\nclass Arm:\n    pass\n",
        "armtraj/_model/kinematics.py": "from .. import _model\n",  # -> package __init__
        "armtraj/_basis/__init__.py": "",
        "armtraj/_basis/jacobi.py": "import armtraj._basis.jacobi\n",  # self-loop
    }
    mods = modules_from_sources(sources)
    imps = {(i.source, i.target) for m in mods.values() for i in collect_imports(m, set(mods))}
    assert ("armtraj", "armtraj._errors") in imps
    assert ("armtraj._model", "armtraj._model.arm") in imps
    assert ("armtraj._model.arm", "armtraj._model.kinematics") in imps
    assert ("armtraj._model.kinematics", "armtraj._model") in imps
    report = check(mods)
    assert not report.violations["a"] and not report.violations["c"] and not report.violations["d"], report.text()
    b = report.violations["b"]
    assert len(b) == 2, report.text()
    assert any(m.startswith("armtraj._basis.jacobi -> armtraj._basis.jacobi") for m in b), report.text()
    assert any(
        m.startswith("armtraj._model -> armtraj._model.arm -> armtraj._model.kinematics -> armtraj._model  (")
        for m in b
    ), report.text()


if __name__ == "__main__":
    r = check(*load_tree())
    print(r.text() or "no violations")
