# The two commands a new user needs: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

LOCK    := constraints.txt

.PHONY: demo test build baseline clean lock

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c $(LOCK) pip

# the pinned versions of constraints.txt: a fresh clone installs what the last `make lock` tested
$(STAMP): $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[test]'
	touch $(STAMP)

build: $(STAMP)
	$(BIN)/pneucosim build

demo: build
	$(BIN)/pneucosim run scenarios/paper-sine.toml --out runs/demo/paper-sine --overwrite
	$(BIN)/pneucosim compare scenarios/paper-sine.toml --tuned scenarios/paper-sine-tuned.toml --out runs/demo/comparison --overwrite --quiet
	@echo "report: runs/demo/paper-sine/report.md; every controller compared: runs/demo/comparison/comparison.md"

test: $(STAMP)
	$(BIN)/ruff check fmus controller orchestrator tests benchmarks
	$(BIN)/ruff format --check fmus controller orchestrator tests benchmarks
	$(BIN)/python -m pytest -q

# refresh the committed regression baseline on purpose (then commit tests/data with a reason)
baseline: $(STAMP)
	$(BIN)/pneucosim reference scenarios/paper-sine.toml --out runs/baseline --overwrite --baseline tests/data

# re-resolve every dependency to its newest release allowed by pyproject.toml and pin the result
lock:
	rm -rf .lock-venv && $(PY) -m venv .lock-venv
	.lock-venv/bin/python -m pip install --quiet --upgrade pip
	.lock-venv/bin/python -m pip install --quiet '.[test]'
	{ sed -n '1,2p' $(LOCK); echo "pip==$$(.lock-venv/bin/python -m pip --version | cut -d' ' -f2)"; \
	  .lock-venv/bin/python -m pip freeze --exclude-editable | grep -iv '^pneucosim'; } > $(LOCK).new
	mv $(LOCK).new $(LOCK) && rm -rf .lock-venv

clean:
	rm -rf fmus/build runs .pytest_cache
