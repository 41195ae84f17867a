# Two entry points: `make demo` (reproduce the paper's figures) and `make test` (lint + tests).
# Each creates the virtual environment .venv on first use.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
LINTED := src tests $(wildcard bench examples)
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/utpp reproduce --out results/paper
	MPLBACKEND=Agg $(BIN)/utpp compare examples/paper_circle_utpp.toml --controllers pp,utpp \
		--runs 2 --out results/paper/circle_compare > /dev/null
	MPLBACKEND=Agg $(BIN)/utpp animate results/paper/circle_compare --out results/paper/circle.gif \
		--max-frames 80

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

test: lint
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

format: $(STAMP)
	$(BIN)/ruff check --fix $(LINTED)
	$(BIN)/ruff format $(LINTED)

bench: $(STAMP)
	$(BIN)/python bench/reference.py
	$(BIN)/python bench/throughput.py
	$(BIN)/python bench/tracker.py
	$(BIN)/python bench/memory.py
	$(BIN)/python bench/memory_simulate.py
	$(BIN)/python bench/opendrive_read.py
	$(BIN)/python bench/polyline_step.py
	$(BIN)/python bench/lanelet_step.py
	$(BIN)/python bench/gym_throughput.py

clean:
	rm -rf $(VENV) results build dist .pytest_cache
	find src tests -name __pycache__ -prune -exec rm -rf {} +  # numba's compiled caches too
