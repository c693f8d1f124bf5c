"""The stamp of the last successful check of the generated Euler–Poisson code against SymPy.

Deriving ``armtraj/_basis/_generated/euler_poisson.py`` afresh takes minutes of SymPy (more than
the rest of the suite's budget, issue 13), so that check runs with ``-m slow``
(``tests/test_symbolic.py::test_committed_code_matches_a_fresh_derivation``). The default suite
checks instead that the generator and the generated file are still the ones that check passed
on: ``tests/golden/symbolic.json`` holds their SHA-256 digests. A change to either file makes
that fast test fail until the derivation is checked again with

    python tests/golden/record_symbolic.py

which re-derives, and writes the stamp only if the fresh derivation equals the committed file.
The derivation is deterministic for a given SymPy; a new SymPy that prints differently is what
the slow test is for.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STAMP = Path(__file__).with_name("symbolic.json")
# the generator and what it generates, relative to the repository root
FILES = ("armtraj/_basis/symbolic.py", "armtraj/_basis/_generated/euler_poisson.py")


def digests() -> dict:
    """SHA-256 of each of :data:`FILES` (hex), by path."""
    return {f: hashlib.sha256((ROOT / f).read_bytes()).hexdigest() for f in FILES}


def recorded() -> dict:
    """The digests recorded in :data:`STAMP` by the last successful :func:`main`."""
    return json.loads(STAMP.read_text(encoding="utf-8"))["sha256"]


def main() -> int:
    import sympy

    from armtraj._basis import symbolic

    if symbolic.OUTPUT.read_text() != symbolic.generate():
        print(
            f"{symbolic.OUTPUT} is stale: run python -m armtraj._basis.symbolic first; stamp not written",
            file=sys.stderr,
        )
        return 1
    STAMP.write_text(json.dumps({"sympy": sympy.__version__, "sha256": digests()}, indent=2) + "\n", encoding="utf-8")
    print(f"the fresh derivation equals the committed file (SymPy {sympy.__version__}); wrote {STAMP}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
