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
      - gptd3/figures/__init__.py
      - gptd3/figures/common.py
      - gptd3/figures/models.py
      - gptd3/io.py
      - gptd3/kinematics.py
      - gptd3/paths.py
      - gptd3/plant.py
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
    metrics:
      - reports/metrics/data.json:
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
      - gptd3/figures/__init__.py
      - gptd3/figures/common.py
      - gptd3/figures/models.py
      - gptd3/gp.py
      - gptd3/io.py
      - gptd3/paths.py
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

  train_stage1:
    cmd: >-
      mkdir -p reports/notebooks &&
      papermill -k python3 --log-level WARNING notebooks/03_train_stage1.ipynb
      reports/notebooks/03_train_stage1.ipynb -p params_path params.yaml -p profile auto -p root .
    deps:
      - notebooks/03_train_stage1.ipynb
      - models/gp
      - gptd3/__init__.py
      - gptd3/config.py
      - gptd3/control.py
      - gptd3/envs/__init__.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation.py
      - gptd3/figures/__init__.py
      - gptd3/figures/common.py
      - gptd3/figures/tracking.py
      - gptd3/gp.py
      - gptd3/io.py
      - gptd3/kinematics.py
      - gptd3/paths.py
      - gptd3/plant.py
      - gptd3/recording.py
      - gptd3/rewards.py
      - gptd3/rl/__init__.py
      - gptd3/rl/policies.py
      - gptd3/rl/train.py
      - gptd3/scenario.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/train_stage1.py
    params:
      - robot
      - plant
      - scenario
      - stage1
      - baselines
    outs:
      - models/stage1
      - reports/notebooks/03_train_stage1.ipynb
      - reports/figures/stage1_fig7.png:
          cache: false
      - reports/figures/stage1_fig7_plant.png:
          cache: false
      - reports/figures/stage1_learning_curves.png:
          cache: false
      - reports/recordings/stage1.rrd:
          cache: false
      - reports/plots/stage1_curves.csv:
          cache: false
    metrics:
      - reports/metrics/stage1.json:
          cache: false

  train_stage2:
    cmd: >-
      mkdir -p reports/notebooks &&
      papermill -k python3 --log-level WARNING notebooks/04_train_stage2.ipynb
      reports/notebooks/04_train_stage2.ipynb -p params_path params.yaml -p profile auto -p root .
    deps:
      - notebooks/04_train_stage2.ipynb
      - models/gp
      - models/stage1
      - gptd3/__init__.py
      - gptd3/config.py
      - gptd3/control.py
      - gptd3/envs/__init__.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation.py
      - gptd3/figures/__init__.py
      - gptd3/figures/common.py
      - gptd3/figures/formation.py
      - gptd3/gp.py
      - gptd3/io.py
      - gptd3/kinematics.py
      - gptd3/paths.py
      - gptd3/plant.py
      - gptd3/recording.py
      - gptd3/rewards.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/policies.py
      - gptd3/rl/train.py
      - gptd3/scenario.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/train_stage2.py
    params:
      - robot
      - plant
      - scenario
      - stage1.action_range
      - stage1.observation
      - baselines
      - formation
      - stage2
    outs:
      - models/stage2
      - reports/notebooks/04_train_stage2.ipynb
      - reports/figures/stage2_fig5.png:
          cache: false
      - reports/figures/stage2_fig8.png:
          cache: false
      - reports/figures/stage2_fig8_plant.png:
          cache: false
      - reports/figures/stage2_fig9.png:
          cache: false
      - reports/recordings/stage2.rrd:
          cache: false
      - reports/plots/stage2_curves.csv:
          cache: false
    metrics:
      - reports/metrics/stage2.json:
          cache: false

  evaluate:
    cmd: >-
      mkdir -p reports/notebooks &&
      papermill -k python3 --log-level WARNING notebooks/05_evaluate.ipynb
      reports/notebooks/05_evaluate.ipynb -p params_path params.yaml -p profile auto -p root .
    deps:
      - notebooks/05_evaluate.ipynb
      - models/gp
      - models/stage1
      - models/stage2
      - reports/metrics/data.json
      - reports/metrics/gp.json
      - reports/metrics/stage1.json
      - reports/metrics/stage2.json
      - gptd3/__init__.py
      - gptd3/config.py
      - gptd3/control.py
      - gptd3/envs/__init__.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation.py
      - gptd3/figures/__init__.py
      - gptd3/figures/common.py
      - gptd3/figures/evaluation.py
      - gptd3/figures/formation.py
      - gptd3/figures/tracking.py
      - gptd3/gp.py
      - gptd3/io.py
      - gptd3/kinematics.py
      - gptd3/paths.py
      - gptd3/plant.py
      - gptd3/recording.py
      - gptd3/report.py
      - gptd3/rewards.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/policies.py
      - gptd3/rl/train.py
      - gptd3/scenario.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/evaluate.py
      - gptd3/stages/train_stage1.py
      - gptd3/stages/train_stage2.py
    params:
      - robot
      - plant
      - scenario
      - stage1
      - baselines
      - formation
      - stage2
      - evaluate
    outs:
      - models/ablations
      - reports/notebooks/05_evaluate.ipynb
      - reports/figures/evaluate_generalisation.png:
          cache: false
      - reports/figures/evaluate_robustness.png:
          cache: false
      - reports/figures/evaluate_gp_value.png:
          cache: false
      - reports/recordings/evaluate.rrd:
          cache: false
      - reports/REPORT.md:
          cache: false
      - reports/results.md:
          cache: false
    metrics:
      - reports/metrics/evaluate.json:
          cache: false
      - reports/metrics/timings.json:
          cache: false

plots:
  - TD3_1 learning curves (episode return per seed):
      template: linear
      x: step
      y:
        reports/plots/stage1_curves.csv: [td3_1_s0, td3_1_s1, td3_1_s2, td3_1_s3, td3_1_s4, td3_1_s5]
  - Formation learning curves (episode total reward):
      template: linear
      x: step
      y:
        reports/plots/stage2_curves.csv: [td3_2_s0, td3_2_s1, td3_2_s2, td3_2_s3, td3_2_s4, td3_2_s5,
                                          ddpg_s0, ddpg_s1, ddpg_s2, td3_s0, td3_s1, td3_s2]
  - reports/figures/stage1_fig7.png
  - reports/figures/stage2_fig8.png
  - reports/figures/evaluate_generalisation.png
  - reports/figures/evaluate_robustness.png
