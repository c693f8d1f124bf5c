# Quick start:  make demo   (venv, install with the plot extra only, regenerate the papers' figures and tables (quick) into out/)
#               make test   (venv, install with the dev extras, run the test suite)
#               make docs   (venv, install with the docs extra, build the API reference into docs/api/_build/html)
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test docs bench sdist clean

# One stamp per set of extras: `make demo` installs only what the demo needs (matplotlib), and a
# later `make test` adds the rest; each stamp is redone when pyproject.toml changes.
$(VENV)/.created:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	touch $@

$(VENV)/.installed-%: pyproject.toml $(VENV)/.created
	$(BIN)/pip install --quiet -e '.[$*]'
	touch $@

demo: $(VENV)/.installed-plot
	$(BIN)/armtraj reproduce --out out --quick

# pytest on every core (pytest-xdist), the tests spread one by one (which balances the two cores
# better than --dist loadfile: 178 s against 214 s), except those of an xdist_group, which run on
# one worker (test_reproduce's module fixture, the reproduce run, is then computed once).
# Bytecode is written (into the ignored __pycache__ folders) even where the environment sets
# PYTHONDONTWRITEBYTECODE: the suite starts hundreds of Python processes, each of which would
# otherwise compile armtraj again (0.3 s), and each worker would rewrite every test module's
# asserts again (pytest caches them as bytecode); 19 s of CPU on this machine.
test: $(VENV)/.installed-dev
	$(BIN)/ruff check armtraj tests benchmarks docs
	$(BIN)/ruff format --check armtraj tests benchmarks docs
	$(BIN)/mypy
	$(BIN)/armtraj warmup
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest -q -n auto --dist loadgroup

docs: $(VENV)/.installed-docs
	$(BIN)/python -m sphinx -b html -W --keep-going -q docs/api docs/api/_build/html
	@echo "API reference: docs/api/_build/html/index.html"

bench: $(VENV)/.installed-dev
	$(BIN)/armtraj warmup
	mkdir -p out
	$(BIN)/python benchmarks/bench_solve.py
	$(BIN)/python benchmarks/bench_via.py
	$(BIN)/python benchmarks/bench_batch.py --n 240
	$(BIN)/python benchmarks/bench_solvers.py --json out/bench_solvers.json
	$(BIN)/python benchmarks/bench_extract.py --json out/bench_extract.json
	$(BIN)/python benchmarks/handwriting_lasa.py --shapes GShape --json out/handwriting_lasa.json

# the source distribution (needs `pip install build`); tests/test_package.py checks its content
sdist: $(VENV)/.installed-dev
	$(BIN)/python -m build --sdist

clean:
	rm -rf $(VENV) out build dist *.egg-info docs/api/_build
