# The two set-up commands of the README: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test check install bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/fieldassembly run --out out --overwrite

# every test and the doctests of the package; the viewer's browser tests are mandatory here: Chromium
# is installed first where it can be (scripts/ensure_browser.py says what to do where it cannot)
test: $(STAMP)
	$(BIN)/python scripts/ensure_browser.py
	MPLBACKEND=Agg FIELDASSEMBLY_REQUIRE_BROWSER=1 $(BIN)/python -m pytest -q -n 2 --doctest-modules src/fieldassembly tests

# a fast subset for development: no test marked slow, no browser test
check: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n 2 -m "not slow and not browser" --doctest-modules src/fieldassembly tests

bench: $(STAMP)
	$(BIN)/python benchmarks/wrench_and_stage.py
	$(BIN)/python benchmarks/montecarlo.py --quick

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
