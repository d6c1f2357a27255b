# The two commands a new user needs: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

LOCK    := constraints.txt

.PHONY: demo test quick build native baseline clean lock tools

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c $(LOCK) pip

# the pinned versions of constraints.txt: a fresh clone installs what the last `make lock` tested
$(STAMP): $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[test]'
	touch $(STAMP)

build: $(STAMP)
	$(BIN)/pneucosim build

# the native C FMUs (no Python at run time): fmus/build/native/, linux64 and (with mingw-w64) win64 binaries
native: $(STAMP)
	$(BIN)/pneucosim build --native

# what the tests of other platforms need from Debian, where it can be had: mingw-w64 (the win64 binaries) and
# Wine (to run them). Without root or apt-get the tests that need them say so and are skipped.
tools:
	@if command -v x86_64-w64-mingw32-gcc >/dev/null && { command -v wine64 >/dev/null || [ -x /usr/lib/wine/wine64 ]; }; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing mingw-w64 and wine64 (Debian packages) for the win64 tests"; \
	  { apt-get install -y -qq gcc-mingw-w64-x86-64 wine64 >/dev/null 2>&1 || \
	    { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq gcc-mingw-w64-x86-64 wine64 >/dev/null 2>&1; }; } || \
	  echo "warning: could not install mingw-w64 and wine64: the win64 tests will be skipped"; \
	else echo "note: no mingw-w64 or Wine here (and no root to install them): the win64 tests will be skipped"; fi

demo: build
	$(BIN)/pneucosim run scenarios/paper-sine.toml --out runs/demo/paper-sine --overwrite
	$(BIN)/pneucosim compare scenarios/paper-sine.toml --tuned scenarios/paper-sine-tuned.toml --tuned scenarios/paper-sine-lqr-tuned.toml --out runs/demo/comparison --overwrite --quiet
	@echo "report: runs/demo/paper-sine/report.md; every controller compared: runs/demo/comparison/comparison.md"

# the suite on every core (JOBS=0: in one process, as before); a file's tests share a worker (tests/conftest.py)
JOBS    ?= auto
test: $(STAMP) tools
	$(BIN)/ruff check api fmus controller orchestrator tests benchmarks
	$(BIN)/ruff format --check api fmus controller orchestrator tests benchmarks
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadgroup

# the edit loop: the unit tests of every floor, no real FMU runs, no clean hosts, no studies (about a minute)
quick: $(STAMP)
	$(BIN)/ruff check api fmus controller orchestrator tests benchmarks
	$(BIN)/python -m pytest -q -m "not integration and not slow"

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
