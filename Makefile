# Two commands do everything on a fresh machine: `make run` and `make test`.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-slow bench lint clean reproduce

$(BIN)/python:
	$(PY) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch first, at constraints.txt's version (another version may pull a CUDA build), then the rest,
# every version from constraints.txt.
$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/pip install -q -c constraints.txt torch
	$(BIN)/pip install -q -c constraints.txt -e ".[test,ray,mujoco]"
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

# The whole paper at its size on every core, its figures, summaries and verdict tables written
# into docs/reproduction/ (docs/reproduction/README.md, "One command"); resumable: the same
# command continues after Ctrl-C or a kill. ARGS=--estimate, --dry-run, --figures fig4, ...;
# a quick look at a smaller scale is gso-reproduce --scale 0.1 (its reports go to outputs/).
reproduce: $(STAMP)
	$(BIN)/gso-reproduce --write-docs $(ARGS)

bench: $(STAMP)
	$(BIN)/python -m benchmarks
	$(BIN)/python -m benchmarks.bench_reproduce --cached
	$(BIN)/python -m benchmarks.bench_live

lint: $(STAMP)
	$(BIN)/ruff check gso_torch sims tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) build *.egg-info
