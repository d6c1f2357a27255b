# The two commands a new user needs: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: demo test build baseline clean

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
	$(BIN)/pneucosim compare scenarios/paper-sine.toml --out runs/demo --quiet
	@echo "report: runs/demo/report.md (the paper scenario; its last section compares the five controllers)"

test: $(STAMP)
	$(BIN)/ruff check fmus controller orchestrator tests benchmarks
	$(BIN)/ruff format --check fmus controller orchestrator tests benchmarks
	$(BIN)/python -m pytest -q

# refresh the committed regression baseline on purpose (then commit tests/data with a reason)
baseline: $(STAMP)
	$(BIN)/pneucosim reference scenarios/paper-sine.toml --out runs/baseline --baseline tests/data

clean:
	rm -rf fmus/build runs .pytest_cache
