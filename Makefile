# recovery_drake: `make demo` runs the paper scenario, `make test` runs the suite.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BASE_STAMP := $(VENV)/.installed-base
TEST_STAMP := $(VENV)/.installed-test
DEPS := pyproject.toml constraints.txt

.PHONY: demo test lint bench bench-accuracy bench-sweep sweep-figures compare-figures figures diagrams browser graphviz clean notebook-pages

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)

$(BASE_STAMP): $(DEPS) | $(VENV)/bin/python
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e .
	touch $@

$(TEST_STAMP): $(BASE_STAMP) $(DEPS)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $@

## demo: simulate the paper scenario into results/paper/, with its 3-D animation
demo: $(BASE_STAMP)
	$(VENV)/bin/recovery-drake simulate --scenario paper --output results/paper \
		--animation results/paper/animation.html

## test: lint, then the whole test suite with warnings as errors, on every core
# PYTHONWARNINGS is set for pytest alone: pip prints ResourceWarnings under it.
test: $(TEST_STAMP) lint browser graphviz
	MPLBACKEND=Agg PYTHONWARNINGS=error DRAKE_DEPRECATION_RUNTIME_SEVERITY=error $(PY) -m pytest -n auto

## browser: Debian's chromium for the animation's screenshot test, where missing
browser:
	@command -v chromium >/dev/null 2>&1 || \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium \
			>/dev/null) || \
		(echo "make: chromium could not be installed (apt-get needs root and Debian's archive); the animation tests need it" >&2; exit 1)

## graphviz: Debian's graphviz, whose dot draws diagram.svg and diagrams/*.svg, where missing
graphviz:
	@command -v dot >/dev/null 2>&1 || \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq graphviz \
			>/dev/null) || \
		(echo "make: graphviz could not be installed (apt-get needs root and Debian's archive); the diagram tests need it" >&2; exit 1)

lint: $(TEST_STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

## bench: the speed issue's before and after in one process (the package at the
## commit before it, from git, beside today's), then the paper scenario (both
## backends) against an independent scipy integration, then the speed
## alternatives that were tried
bench: $(TEST_STAMP)
	$(PY) -m benchmarks.before_after
	$(PY) -m benchmarks.bench_paper
	$(PY) -m benchmarks.speed_alternatives

## bench-accuracy: 200 samples of each shipped sweep spec with the shipped
## integrator and a tight runge_kutta5 reference (about an hour on 2 cores)
bench-accuracy: $(TEST_STAMP)
	$(PY) -m benchmarks.accuracy

## bench-sweep: 1000 samples of the paper start box, serial against a local Dask cluster
bench-sweep: $(TEST_STAMP)
	$(PY) -m benchmarks.bench_sweep

## figures: re-make the README's pictures (docs/) from a paper run and a realistic run
figures: demo browser
	cp results/paper/fig4_positions.png results/paper/fig5_angles.png docs/
	$(PY) -m tools.screenshot results/paper/animation.html docs/animation.png \
		--time 0 --time 2 --time 4 --time 10
	$(VENV)/bin/recovery-drake simulate --scenario realistic --output results/realistic \
		--animation results/realistic/animation.html
	cp results/realistic/fig4_positions.png docs/realistic_fig4_positions.png
	cp results/realistic/fig6_disturbances.png docs/realistic_fig6_disturbances.png
	cp results/realistic/fig7_estimate.png docs/realistic_fig7_estimate.png
	cp results/realistic/fig8_grasp.png docs/realistic_fig8_grasp.png
	$(PY) -m tools.screenshot results/realistic/animation.html docs/realistic_animation.png \
		--time 0 --time 3 --time 4.7 --time 9

## sweep-figures: run the two shipped sweeps (about 30 minutes on 2 cores; --resume
## completes an interrupted one) and copy their report figures into docs/
sweep-figures: $(BASE_STAMP)
	$(VENV)/bin/recovery-drake sweep --spec paper_start_box \
		--output results/sweeps/paper_start_box --resume
	$(VENV)/bin/recovery-drake sweep --spec realistic_disturbances \
		--output results/sweeps/realistic_disturbances --resume
	for name in success_rate capture_map distributions; do \
		cp results/sweeps/paper_start_box/report/$$name.png docs/sweep_paper_$$name.png && \
		cp results/sweeps/realistic_disturbances/report/$$name.png \
			docs/sweep_realistic_$$name.png || exit 1; \
	done

## compare-figures: the paper's strategy against the predictive one on 1000 samples of
## realistic_disturbances (2.7 hours measured on 2 cores; --resume completes or extends it),
## its table and figures copied into docs/
COMPARE_SAMPLES ?= 1000
compare-figures: $(BASE_STAMP)
	$(VENV)/bin/recovery-drake compare --spec realistic_disturbances \
		--strategies paper,predictive --samples $(COMPARE_SAMPLES) \
		--output results/compare_realistic --resume
	cp results/compare_realistic/comparison/table.md docs/compare_realistic_table.md
	for name in success_rate capture_delay relative_speed peak_torques; do \
		cp results/compare_realistic/comparison/$$name.png docs/compare_realistic_$$name.png \
			|| exit 1; \
	done

## diagrams: re-make every diagrams/*.svg (each script builds, simulates, draws)
diagrams: $(BASE_STAMP) graphviz
	for script in diagrams/*.py; do $(PY) $$script || exit 1; done

## notebook-pages: execute notebooks/*.ipynb in full and render each to docs/notebooks/<name>.html
notebook-pages: $(TEST_STAMP)
	MPLBACKEND=Agg $(PY) -m tools.render_notebooks

clean:
	rm -rf $(VENV) results build *.egg-info
