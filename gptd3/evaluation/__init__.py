"""Evaluation as library code: rollouts, per-episode metrics, summaries and paired improvements.

* :mod:`~gptd3.evaluation.metrics`: settling (with a dwell), IAE, RMSE, bootstrap intervals;
* :mod:`~gptd3.evaluation.scores`: scores over scenarios x seeds with rliable (the speed score, IQM, its
  stratified interval, the probability of improvement);
* :mod:`~gptd3.evaluation.resample`: bootstrap replicates of a run's metrics and its two seed sets;
* :mod:`~gptd3.evaluation.tracking_rollouts`: stage-1 controllers from the test starts on each backend;
* :mod:`~gptd3.evaluation.formation_rollouts`: stage-2 methods, their metrics and improvements;
* :mod:`~gptd3.evaluation.generalisation`: a grid of start poses around several leader paths;
* :mod:`~gptd3.evaluation.robustness`: sweeps of plant perturbations for both stages;
* :mod:`~gptd3.evaluation.parallel`: independent tasks over processes.
"""
