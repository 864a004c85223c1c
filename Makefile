# One toolchain for gptd3. Every target creates the virtual environment if it is missing.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export PATH := $(abspath $(VENV))/bin:$(PATH)
export DVC_NO_ANALYTICS := 1
export MPLBACKEND := Agg

.PHONY: setup test lint reproduce bench lab lock readme

$(STAMP): environment/requirements.txt environment/constraints.txt pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment/requirements.txt -c environment/constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

setup: $(STAMP)  ## create .venv and install the pinned environment

lint: setup  ## ruff over package, tests and notebooks
	$(PY) -m ruff check gptd3 tests notebooks

test: lint  ## the test suite (what CI runs)
	$(PY) -m pytest

reproduce: setup  ## run the whole DVC pipeline on the default profile
	dvc repro
	$(PY) -m gptd3.report

readme: setup  ## copy the generated results (reports/results.md) into README.md
	$(PY) -m gptd3.report

bench: setup  ## micro-benchmarks -> reports/metrics/bench.json
	$(PY) -m gptd3.bench

lab: setup  ## explore the notebooks in JupyterLab
	jupyter lab notebooks/

lock: setup  ## refresh environment/constraints.txt from the installed environment
	$(PY) -m pip freeze --exclude-editable | grep -v '^torch==' > environment/constraints.txt.new
	{ echo '# Every transitive dependency, pinned (pip freeze); regenerate with make lock.'; echo 'torch==2.13.0'; cat environment/constraints.txt.new; } > environment/constraints.txt
	rm environment/constraints.txt.new
