"""The workflow's runtime, apart from the calibration science: how a rule's job runs its stage.

- :mod:`calib.runtime.runner`: :func:`~calib.runtime.runner.run_script` (a rule's script as
  one job, in a thread of the Snakemake process or in a process forked from a fork server).
- :mod:`calib.runtime.stage_log`: the :func:`~calib.runtime.stage_log.stage` decorator (each
  stage's log, its clean failure).

Nothing of the science imports it; it imports no pandas, no pyarrow at its top, so that the
workflow, which imports it when it reads its rules, starts fast.
"""
