# recovery_drake: `make demo` runs the paper scenario, `make test` runs the suite.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BASE_STAMP := $(VENV)/.installed-base
TEST_STAMP := $(VENV)/.installed-test
DEPS := pyproject.toml constraints.txt

.PHONY: demo test lint bench figures clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)

$(BASE_STAMP): $(DEPS) | $(VENV)/bin/python
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e .
	touch $@

$(TEST_STAMP): $(BASE_STAMP) $(DEPS)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $@

## demo: simulate the paper scenario into results/paper/
demo: $(BASE_STAMP)
	$(VENV)/bin/recovery-drake simulate --scenario paper --output results/paper

## test: lint, then the whole test suite
test: $(TEST_STAMP) lint
	MPLBACKEND=Agg $(PY) -m pytest

lint: $(TEST_STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

## bench: time the paper scenario against an independent scipy integration
bench: $(TEST_STAMP)
	$(PY) benchmarks/bench_paper.py

## figures: re-make the README's pictures (docs/) from a paper run
figures: demo
	cp results/paper/fig4_positions.png results/paper/fig5_angles.png docs/

clean:
	rm -rf $(VENV) results build *.egg-info
