# The two set-up commands of the README: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test fuzz lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/dlcc demo

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest

# The fuzz suite of tests/test_fuzz.py at FUZZ_EXAMPLES examples per loader (6 loaders and
# export-mjcf; 300 for CLI simulate; CI runs a few hundred): prints the counts, fuzz-report.txt.
FUZZ_EXAMPLES ?= 14000
fuzz: $(VENV)/.installed-test
	DLCC_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) DLCC_FUZZ_REPORT=fuzz-report.txt \
		$(BIN)/python -W error::RuntimeWarning -m pytest -s tests/test_fuzz.py

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_capacity.py

clean:
	rm -rf $(VENV) build src/*.egg-info
