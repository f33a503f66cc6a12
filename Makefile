# Two commands set everything up on a fresh machine: `make run` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-test

.PHONY: run test lint bench clean chromium

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[sweep,animate]'
	touch $@

$(TSTAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[test]'
	touch $@ $(STAMP)

run: $(STAMP)
	$(BIN)/quadmanip run example2 --out results/example2 --overwrite

test: $(TSTAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/lint-imports
	@$(MAKE) --no-print-directory chromium
	$(BIN)/python -m pytest -q -x --durations=15

# The HTML viewer's browser test drives Debian's `chromium` (a browser download cannot be
# reached here). Installed as root with one line said first; QUADMANIP_NO_APT=1 skips it,
# and without it the test is skipped with a message naming the package.
chromium:
	@if command -v chromium >/dev/null; then :; \
	elif [ -n "$$QUADMANIP_NO_APT" ]; then echo "make: QUADMANIP_NO_APT set: not installing Debian's chromium; the browser test will be skipped"; \
	elif [ "$$(id -u)" = 0 ]; then echo "make: installing Debian's package 'chromium' (apt-get install chromium) for the HTML viewer's browser test; QUADMANIP_NO_APT=1 skips this"; \
	  { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } || echo "make: could not install chromium; the browser test will be skipped"; \
	else echo "make: Debian's package 'chromium' is missing and this is not root; the browser test will be skipped (sudo apt-get install chromium)"; fi

lint: $(TSTAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/lint-imports

bench: $(TSTAMP)
	$(BIN)/python benchmarks/dynamics.py
	$(BIN)/python benchmarks/closed_loop.py

clean:
	rm -rf $(VENV) results .pytest_cache .mypy_cache
