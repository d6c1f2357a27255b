# The two commands a new user needs: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: demo test lint build clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

build: $(STAMP)
	$(BIN)/pneucosim build

demo: build
	$(BIN)/pneucosim run scenarios/paper-sine.toml --out runs/demo
	@echo "report: runs/demo/report.md"

test: $(STAMP)
	$(BIN)/ruff check fmus controller orchestrator tests benchmarks
	$(BIN)/ruff format --check fmus controller orchestrator tests benchmarks
	$(BIN)/python -m pytest -q

clean:
	rm -rf fmus/build runs .pytest_cache
