# The gptd3 pipeline: one stage = one numbered notebook = one gptd3.stages module, run by the stage
# runner `python -m gptd3.run <stage>` (checks params.yaml, executes the notebook with papermill into
# reports/notebooks/, shows progress). Each stage lists the params it reads; its gptd3/ deps are the
# import closure of its notebook and the runner, written by `make dvc-deps` (a test checks them); the
# report stage also depends on the templates of the documents it renders (reports/templates/).
# `--profile auto` runs the default profile, or smoke when CI is set.
stages:
  synthesize:
    cmd: python -m gptd3.run synthesize
    deps:
      - notebooks/01_synthesize_data.ipynb
      - gptd3/__init__.py
      - gptd3/core/__init__.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/synthesize.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/models.py
      - gptd3/viz/palette.py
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
      - reports/metrics/data.json:
          cache: false

  fit_gp:
    cmd: python -m gptd3.run fit_gp
    deps:
      - notebooks/02_fit_gp.ipynb
      - data/samples.csv
      - data/test.csv
      - gptd3/__init__.py
      - gptd3/core/__init__.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/fit_gp.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/models.py
      - gptd3/viz/palette.py
    params:
      - gp
    outs:
      - models/gp
      - reports/notebooks/02_fit_gp.ipynb
      - reports/figures/gp_fig6.png:
          cache: false
      - reports/figures/gp_calibration.png:
          cache: false
      - reports/figures/gp_transient.png:
          cache: false
      - reports/metrics/gp.json:
          cache: false

  train_stage1:
    cmd: python -m gptd3.run train_stage1
    deps:
      - notebooks/03_train_stage1.ipynb
      - models/gp
      - gptd3/__init__.py
      - gptd3/agents/__init__.py
      - gptd3/agents/trackers.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/control/mppi.py
      - gptd3/core/__init__.py
      - gptd3/core/codebase.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/core/registry.py
      - gptd3/envs/__init__.py
      - gptd3/envs/batch.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/metrics.py
      - gptd3/evaluation/reachability.py
      - gptd3/evaluation/selection.py
      - gptd3/evaluation/tracking_rollouts.py
      - gptd3/evaluation/validation.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/fused.py
      - gptd3/rl/jobs.py
      - gptd3/rl/policies.py
      - gptd3/rl/runner.py
      - gptd3/rl/train.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/train_stage1.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/tracking.py
      - gptd3/viz/palette.py
      - gptd3/viz/recording.py
    params:
      - robot
      - plant
      - scenario
      - stage1
      - baselines
      - evaluate.ablations
      - rl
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
      - reports/metrics/stage1.json:
          cache: false

  train_stage2:
    cmd: python -m gptd3.run train_stage2
    deps:
      - notebooks/04_train_stage2.ipynb
      - models/gp
      - models/stage1
      - gptd3/__init__.py
      - gptd3/agents/__init__.py
      - gptd3/agents/formations.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/core/__init__.py
      - gptd3/core/codebase.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/core/registry.py
      - gptd3/envs/__init__.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/formation_rollouts.py
      - gptd3/evaluation/metrics.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/fused.py
      - gptd3/rl/jobs.py
      - gptd3/rl/policies.py
      - gptd3/rl/runner.py
      - gptd3/rl/train.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/train_stage2.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/formation.py
      - gptd3/viz/palette.py
      - gptd3/viz/recording.py
    params:
      - robot
      - plant
      - scenario
      - stage1
      - baselines
      - formation
      - stage2
      - evaluate.ablations
      - rl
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
      - reports/metrics/stage2.json:
          cache: false

  evaluate:
    cmd: python -m gptd3.run evaluate
    deps:
      - notebooks/05_evaluate.ipynb
      - models/gp
      - models/stage1
      - models/stage2
      - reports/metrics/stage1.json
      - reports/metrics/stage2.json
      - gptd3/__init__.py
      - gptd3/agents/__init__.py
      - gptd3/agents/formations.py
      - gptd3/agents/trackers.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/control/mppi.py
      - gptd3/core/__init__.py
      - gptd3/core/codebase.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/core/registry.py
      - gptd3/envs/__init__.py
      - gptd3/envs/batch.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/formation_rollouts.py
      - gptd3/evaluation/generalisation.py
      - gptd3/evaluation/metrics.py
      - gptd3/evaluation/parallel.py
      - gptd3/evaluation/reachability.py
      - gptd3/evaluation/robustness.py
      - gptd3/evaluation/tracking_rollouts.py
      - gptd3/evaluation/validation.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/fused.py
      - gptd3/rl/jobs.py
      - gptd3/rl/policies.py
      - gptd3/rl/train.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/evaluate.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/evaluation.py
      - gptd3/viz/palette.py
      - gptd3/viz/recording.py
    params:
      - robot
      - plant
      - scenario
      - stage1
      - baselines
      - formation
      - stage2
      - evaluate
      - rl
    outs:
      - reports/notebooks/05_evaluate.ipynb
      - reports/figures/evaluate_generalisation.png:
          cache: false
      - reports/figures/evaluate_robustness.png:
          cache: false
      - reports/figures/evaluate_gp_value.png:
          cache: false
      - reports/recordings/evaluate.rrd:
          cache: false
      - reports/metrics/evaluate.json:
          cache: false

  adapt:
    cmd: python -m gptd3.run adapt
    deps:
      - notebooks/06_adapt.ipynb
      - data/samples.csv
      - models/gp
      - models/stage1
      - reports/metrics/stage1.json
      - gptd3/__init__.py
      - gptd3/agents/__init__.py
      - gptd3/agents/trackers.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/control/mppi.py
      - gptd3/core/__init__.py
      - gptd3/core/codebase.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/core/registry.py
      - gptd3/envs/__init__.py
      - gptd3/envs/batch.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/adapt.py
      - gptd3/evaluation/adaptation.py
      - gptd3/evaluation/metrics.py
      - gptd3/evaluation/parallel.py
      - gptd3/evaluation/tracking_rollouts.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/fused.py
      - gptd3/rl/jobs.py
      - gptd3/rl/policies.py
      - gptd3/rl/train.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/adapt.py
      - gptd3/stages/common.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/adapt.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/palette.py
      - gptd3/viz/recording.py
    params:
      - robot
      - plant
      - data
      - gp
      - scenario
      - stage1
      - baselines
      - adapt
      - rl
    outs:
      - models/adapt
      - reports/notebooks/06_adapt.ipynb
      - reports/figures/adapt_data_efficiency.png:
          cache: false
      - reports/recordings/adapt.rrd:
          cache: false
      - reports/metrics/adapt.json:
          cache: false

  state_gp:
    cmd: python -m gptd3.run state_gp
    deps:
      - notebooks/07_state_gp.ipynb
      - data/samples.csv
      - data/test.csv
      - gptd3/__init__.py
      - gptd3/agents/__init__.py
      - gptd3/agents/trackers.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/control/mppi.py
      - gptd3/core/__init__.py
      - gptd3/core/codebase.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/core/registry.py
      - gptd3/envs/__init__.py
      - gptd3/envs/batch.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/formation.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/generalisation.py
      - gptd3/evaluation/metrics.py
      - gptd3/evaluation/parallel.py
      - gptd3/evaluation/reachability.py
      - gptd3/evaluation/state_gp.py
      - gptd3/evaluation/tracking_rollouts.py
      - gptd3/evaluation/validation.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/rl/__init__.py
      - gptd3/rl/adapters.py
      - gptd3/rl/fused.py
      - gptd3/rl/jobs.py
      - gptd3/rl/policies.py
      - gptd3/rl/runner.py
      - gptd3/rl/train.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/state_gp.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/figures/state_gp.py
      - gptd3/viz/palette.py
      - gptd3/viz/recording.py
    params:
      - robot
      - plant
      - data
      - gp
      - scenario
      - stage1
      - baselines.mppi
      - evaluate.grid
      - state_gp
      - rl
      - runner
    outs:
      - models/state_gp
      - reports/notebooks/07_state_gp.ipynb
      - reports/figures/state_gp.png:
          cache: false
      - reports/recordings/state_gp.rrd:
          cache: false
      - reports/metrics/state_gp.json:
          cache: false

  report:
    cmd: python -m gptd3.run report
    deps:
      - notebooks/08_report.ipynb
      - reports/templates/claims.md.j2
      - reports/templates/claims.yaml
      - reports/templates/findings.md.j2
      - reports/templates/report.md.j2
      - reports/templates/results.md.j2
      - reports/templates/state_gp.md.j2
      - reports/metrics/data.json
      - reports/metrics/gp.json
      - reports/metrics/stage1.json
      - reports/metrics/stage2.json
      - reports/metrics/evaluate.json
      - reports/metrics/adapt.json
      - reports/metrics/state_gp.json
      - reports/previous/torque_limited/claims.json
      - gptd3/__init__.py
      - gptd3/control/__init__.py
      - gptd3/control/laws.py
      - gptd3/core/__init__.py
      - gptd3/core/config/__init__.py
      - gptd3/core/config/base.py
      - gptd3/core/config/baselines.py
      - gptd3/core/config/config.py
      - gptd3/core/config/episode.py
      - gptd3/core/config/evaluation.py
      - gptd3/core/config/identification.py
      - gptd3/core/config/learner.py
      - gptd3/core/config/loader.py
      - gptd3/core/config/robots.py
      - gptd3/core/config/stage1.py
      - gptd3/core/config/stage2.py
      - gptd3/core/io.py
      - gptd3/core/notebook.py
      - gptd3/core/numerics.py
      - gptd3/core/paths.py
      - gptd3/core/progress.py
      - gptd3/envs/__init__.py
      - gptd3/envs/batch.py
      - gptd3/envs/dynamics.py
      - gptd3/envs/rewards.py
      - gptd3/envs/tracking.py
      - gptd3/evaluation/__init__.py
      - gptd3/evaluation/adapt.py
      - gptd3/evaluation/metrics.py
      - gptd3/evaluation/resample.py
      - gptd3/evaluation/tracking_rollouts.py
      - gptd3/models/__init__.py
      - gptd3/models/gp.py
      - gptd3/report/__init__.py
      - gptd3/report/claims.py
      - gptd3/report/findings.py
      - gptd3/report/headline.py
      - gptd3/report/render.py
      - gptd3/robot/__init__.py
      - gptd3/robot/data.py
      - gptd3/robot/kinematics.py
      - gptd3/robot/physics.py
      - gptd3/robot/plant.py
      - gptd3/robot/scenario.py
      - gptd3/run.py
      - gptd3/stages/__init__.py
      - gptd3/stages/common.py
      - gptd3/stages/report.py
      - gptd3/viz/__init__.py
      - gptd3/viz/figures/__init__.py
      - gptd3/viz/figures/common.py
      - gptd3/viz/palette.py
    params:
      - robot
      - plant
      - data
      - scenario
      - stage1
      - stage2
    outs:
      - reports/notebooks/08_report.ipynb
      - reports/REPORT.md:
          cache: false
      - reports/results.md:
          cache: false
      - reports/metrics/claims.json:
          cache: false
      - reports/metrics/timings.json:
          cache: false
    metrics:
      - reports/metrics/headline.json:
          cache: false

plots:
  - TD3_1 learning curves (episode return per seed):
      template: linear
      x: step
      x_label: learning step
      y_label: episode return
      y:
        reports/plots/stage1_curves.csv: [td3_1_s0, td3_1_s1, td3_1_s2, td3_1_s3, td3_1_s4, td3_1_s5,
                                          td3_1_s6, td3_1_s7, td3_1_s8, td3_1_s9]
  - Formation learning curves (episode total reward):
      template: linear
      x: step
      x_label: learning step (transitions of the four followers)
      y_label: episode total reward
      y:
        reports/plots/stage2_curves.csv: [td3_2_s0, td3_2_s1, td3_2_s2, td3_2_s3, td3_2_s4, td3_2_s5,
                                          ddpg_s0, ddpg_s1, ddpg_s2, td3_s0, td3_s1, td3_s2]
  - reports/figures/stage1_fig7.png
  - reports/figures/stage2_fig8.png
  - reports/figures/evaluate_generalisation.png
  - reports/figures/evaluate_robustness.png
  - reports/figures/adapt_data_efficiency.png
