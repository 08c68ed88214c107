# Two commands do everything on a fresh machine: `make run` and `make test`.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-slow bench lint clean

$(BIN)/python:
	$(PY) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[test,ray,mujoco]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/gso-run experiment=demo

test: $(STAMP)
	$(BIN)/ruff check gso_torch sims tests benchmarks
	$(BIN)/mypy
	$(BIN)/python -m pytest -q -n auto -m "not slow"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n auto -m slow

bench: $(STAMP)
	$(BIN)/python -m benchmarks

lint: $(STAMP)
	$(BIN)/ruff check gso_torch sims tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) build *.egg-info
