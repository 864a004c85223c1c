"""Stage entry points, one module per pipeline stage (and per notebook and dvc.yaml stage):

``synthesize`` (01), ``fit_gp`` (02), ``train_stage1`` (03), ``train_stage2`` (04), ``evaluate`` (05),
``report`` (06).
Each module's ``run(cfg, paths)`` reads its inputs, writes its outputs atomically and returns a
:class:`~gptd3.stages.common.StageResult` for the notebook to display. This package imports none of
them, so each dvc.yaml stage depends only on the code it runs.
"""
