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

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

test: lint
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

format: $(STAMP)
	$(BIN)/ruff check --fix $(LINTED)
	$(BIN)/ruff format $(LINTED)

bench: $(STAMP)
	$(BIN)/python bench/throughput.py

clean:
	rm -rf $(VENV) results build dist .pytest_cache
