# Three entry points: `make demo` (reproduce the paper's figures), `make test` (lint, type
# check, tests, and the smoke test of the built wheel) and `make docs` (the documentation site
# in site/, its tutorials executed). Each creates the virtual environment
# .venv on first use, with $(PYTHON) (`make test PYTHON=python3.12`; a .venv of another Python
# version is made anew).
PYTHON ?= python3.11
SMOKE_PYTHON ?= $(PYTHON)
# options of tools/smoke.py; make test leaves out its two long studies (CI runs them on the
# other interpreters)
SMOKE_FLAGS ?=
# test processes (pytest-xdist; each test file runs whole in one, so its compiled cases are
# shared by its tests): one per core
TEST_WORKERS ?= auto
VENV := .venv
BIN := $(VENV)/bin
LINTED := src tests tools docs/tutorials $(wildcard bench examples)
PYVER := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')
STAMP := $(VENV)/.installed-$(PYVER)
DOCS_STAMP := $(VENV)/.installed-docs-$(PYVER)

.PHONY: demo test unit lint typecheck smoke format bench docs clean

$(STAMP): pyproject.toml
	@test -n "$(PYVER)" || { echo "make: $(PYTHON) does not run" >&2; exit 1; }
	test "$$($(BIN)/python -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" \
		= "$(PYVER)" || { rm -rf $(VENV) && $(PYTHON) -m venv $(VENV); }
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/utpp reproduce --out results/paper
	$(BIN)/utpp examples paper_circle_utpp --out results/paper/exp
	MPLBACKEND=Agg $(BIN)/utpp compare results/paper/exp/paper_circle_utpp.toml --controllers pp,utpp \
		--runs 2 --out results/paper/circle_compare > /dev/null
	MPLBACKEND=Agg $(BIN)/utpp animate results/paper/circle_compare --out results/paper/circle.gif \
		--max-frames 80

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

typecheck: $(STAMP)
	$(BIN)/mypy  # the files and options are in pyproject.toml

# the test suite and the smoke test side by side (each prints its output when it ends): the
# smoke test compiles on one core, the suite uses what it leaves; the smoke test without its
# two long studies (study --regimes --quick and baselines), which the suite runs from the
# source tree and `make smoke` from the wheel
test: lint typecheck
	$(MAKE) --no-print-directory -j 2 --output-sync=target unit smoke SMOKE_FLAGS=--no-studies

unit: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# the wheel built, installed into a fresh venv in a temporary folder and every command run
# from an empty folder (tools/smoke.py); SMOKE_PYTHON is the venv's interpreter, or several
# (SMOKE_PYTHON="python3.11 python3.13"), whose smoke tests then run side by side
smoke:
	$(PYTHON) tools/smoke.py --python $(SMOKE_PYTHON) $(SMOKE_FLAGS)

# the site with mkdocs --strict (a broken link, a missing reference or a docstring that fails
# to render fails it); the tutorials run in a Jupyter kernel of the venv while it builds
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --site-dir site

format: $(STAMP)
	$(BIN)/ruff check --fix $(LINTED)
	$(BIN)/ruff format $(LINTED)

bench: $(STAMP)
	$(BIN)/python bench/reference.py
	$(BIN)/python bench/throughput.py
	$(BIN)/python bench/tracker.py
	$(BIN)/python bench/memory.py
	$(BIN)/python bench/memory_simulate.py
	$(BIN)/python bench/startup.py
	$(BIN)/python bench/opendrive_read.py
	$(BIN)/python bench/polyline_step.py
	$(BIN)/python bench/lanelet_step.py
	$(BIN)/python bench/gym_throughput.py
	$(BIN)/python bench/cost.py

clean:
	rm -rf $(VENV) results build dist site .pytest_cache .mypy_cache .ruff_cache
	rm -rf $${TMPDIR:-/tmp}/utpp-smoke-*  # folders of a smoke test that was killed or --keep
	find src tests -name __pycache__ -prune -exec rm -rf {} +  # numba's compiled caches too
