# One toolchain for gptd3. Every target creates the virtual environment if it is missing.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export PATH := $(abspath $(VENV))/bin:$(PATH)
export DVC_NO_ANALYTICS := 1

.PHONY: setup test lint reproduce check-repro sweep budget bench lab scratch lab-reset dvc-deps lock readme review-shots

$(STAMP): environment/requirements.txt environment/requirements-nodeps.txt environment/constraints.txt pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment/requirements.txt -c environment/constraints.txt
	$(PY) -m pip install --quiet --no-deps -r environment/requirements-nodeps.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

setup: $(STAMP)  ## create .venv and install the pinned environment

lint: setup  ## ruff over package, tests and notebooks (style: ruff format)
	$(PY) -m ruff check gptd3 tests notebooks
	$(PY) -m ruff format --check --quiet gptd3 tests

test: lint  ## the test suite (what CI runs), its files spread over every core (pytest-xdist)
	$(PY) -m pytest -n auto --dist loadfile

reproduce: setup  ## check params.yaml, run the whole DVC pipeline on the default profile, refresh the README
	@$(PY) -m gptd3.core.config params.yaml
	dvc repro
	$(PY) -m gptd3.report.render

check-repro: setup  ## rerun the smoke stages synthesize, fit_gp, train_stage1 pinned and on a narrower instruction set; list the metrics that differ (exit 1 if any)
	$(PY) -m gptd3.tools.check_repro

sweep: setup  ## train + evaluate TD3_1 over settings x seeds, e.g. ARGS="--profile smoke --seeds 0,1 --set stage1.reward.k_e=2,3 --name ke" (docs/sweeps.md)
	$(PY) -m gptd3.sweep $(ARGS)

SEEDS10 := 0,1,2,3,4,5,6,7,8,9
budget: setup  ## does TD3_1 need more training? TD3_1 at 40k/160k/640k and the residual at 40k/160k learning steps, then each candidate cause at 40k, 10 seeds each (hours; resumes): reports/sweeps/{budget,budget_residual,causes}/
	$(PY) -m gptd3.sweep --name budget --seeds $(SEEDS10) --set stage1.total_steps=40000,160000,640000 --plant --no-robustness $(ARGS)
	$(PY) -m gptd3.sweep --name budget_residual --family td3_residual --seeds $(SEEDS10) --set stage1.total_steps=40000,160000 --plant --no-robustness $(ARGS)
	$(PY) -m gptd3.sweep --name causes --seeds $(SEEDS10) --ablation paper,observation,mlp_actor,mlp_actor_observation,noise_0.3,dense_k_e_1,dense_k_e_4 $(ARGS)
	$(PY) -m gptd3.report.budget

readme: setup  ## copy the generated results (reports/results.md) into README.md
	$(PY) -m gptd3.report.render

bench: setup  ## micro-benchmarks -> reports/metrics/bench.json
	$(PY) -m gptd3.bench

scratch: setup  ## fill scratch/ (git-ignored) for exploring: notebook copies and a smoke-profile run
	$(PY) -m gptd3.workspace fill

LAB_ARGS ?=
# Jupyter refuses to start as root without --allow-root (containers, CI images and these machines run as root).
LAB_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root,)

lab: scratch  ## JupyterLab on scratch/: explore without touching the tracked notebooks or the results; extra flags: LAB_ARGS="--no-browser --port 8899"
	jupyter lab --notebook-dir=scratch $(LAB_ROOT) $(LAB_ARGS)

lab-reset: setup  ## replace scratch/'s notebook copies with the tracked ones and redo its smoke run (edits there are lost)
	$(PY) -m gptd3.workspace fill --reset

review-shots: setup  ## a screenshot of every recording in the Rerun web viewer and of `dvc plots show` -> reports/figures/recordings/ (not in CI)
	@command -v chromium >/dev/null || { echo "review-shots: installing Debian's chromium (apt-get install chromium)"; apt-get install -y -q chromium; }
	@test -x .venv-review/bin/python || { echo "review-shots: installing Playwright 1.65.2 into .venv-review (it drives chromium)"; python3 -m venv .venv-review && .venv-review/bin/pip install --quiet playwright==1.65.2; }
	PATH=$(VENV)/bin:$$PATH PYTHONPATH=. .venv-review/bin/python -m gptd3.review --plots --rerun $(VENV)/bin/rerun --dvc $(VENV)/bin/dvc --chromium $$(command -v chromium) $(ARGS)

dvc-deps: setup  ## rewrite the gptd3/ deps of every dvc.yaml stage from its notebook's import closure
	$(PY) -m gptd3.core.codebase

lock: setup  ## refresh environment/constraints.txt from the installed environment
	$(PY) -m pip freeze --exclude-editable | grep -v '^torch==' > environment/constraints.txt.new
	{ echo '# Every transitive dependency as resolved on '$$(date +%F)' (pip freeze), used as pip constraints so a'; echo '# fresh install resolves to the same versions. Regenerate with `make lock`.'; echo 'torch==2.13.0'; cat environment/constraints.txt.new; } > environment/constraints.txt
	rm environment/constraints.txt.new
