# The gptd3 pipeline: one stage = one numbered notebook = one gptd3.stages module.
# Each stage lists exactly the params it reads and the package modules it imports (a test checks both).
# `profile auto` runs the default profile, or smoke when CI is set.
stages:
  synthesize:
    cmd: >-
      mkdir -p reports/notebooks &&
      papermill -k python3 --log-level WARNING notebooks/01_synthesize_data.ipynb
      reports/notebooks/01_synthesize_data.ipynb -p params_path params.yaml -p profile auto -p root .
    deps:
      - notebooks/01_synthesize_data.ipynb
      - gptd3/__init__.py
      - gptd3/config.py
      - gptd3/data.py
      - gptd3/io.py
      - gptd3/kinematics.py
      - gptd3/paths.py
      - gptd3/plant.py
      - gptd3/plots.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/synthesize.py
    params:
      - robot
      - plant
      - data
      - scenario.dt_s
    outs:
      - data/samples.csv
      - data/test.csv
      - data/config.json
      - reports/notebooks/01_synthesize_data.ipynb
      - reports/figures/data_samples.png:
          cache: false

  fit_gp:
    cmd: >-
      mkdir -p reports/notebooks &&
      papermill -k python3 --log-level WARNING notebooks/02_fit_gp.ipynb
      reports/notebooks/02_fit_gp.ipynb -p params_path params.yaml -p profile auto -p root .
    deps:
      - notebooks/02_fit_gp.ipynb
      - data/samples.csv
      - data/test.csv
      - gptd3/__init__.py
      - gptd3/config.py
      - gptd3/gp.py
      - gptd3/io.py
      - gptd3/paths.py
      - gptd3/plots.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/fit_gp.py
    params:
      - gp
    outs:
      - models/gp
      - reports/notebooks/02_fit_gp.ipynb
      - reports/figures/gp_fig6.png:
          cache: false
      - reports/figures/gp_calibration.png:
          cache: false
    metrics:
      - reports/metrics/gp.json:
          cache: false
