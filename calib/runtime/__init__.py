"""The workflow's runtime, apart from the calibration science: how a run finds its campaigns,
plans and runs its jobs, and ends.

- :mod:`calib.runtime.cli`: the ``medrue`` command.
- :mod:`calib.runtime.campaigns`, :mod:`calib.runtime.inputs`, :mod:`calib.runtime.fleet`,
  :mod:`calib.runtime.campaign_plan`: what ``workflow/rules/common.smk`` computes at the parse
  (the campaigns, each job's inputs, the fleet's pages, one job per campaign).
- :mod:`calib.runtime.settings`: a rule's settings as an input file of its own.
- :mod:`calib.runtime.runner`: :func:`~calib.runtime.runner.run_script` (a rule's script as
  one job, in a thread of the Snakemake process or in a process forked from a fork server);
  :mod:`calib.runtime.preload`, what the fork server computes once.
- :mod:`calib.runtime.stage_log`: the :func:`~calib.runtime.stage_log.stage` decorator (each
  stage's log, its clean failure).
- :mod:`calib.runtime.codehash`, :mod:`calib.runtime.code_versions`: each stage's code version.
- :mod:`calib.runtime.campaign_jobs`, :mod:`calib.runtime.stale`, :mod:`calib.runtime.summary`,
  :mod:`calib.runtime.shutdown`: a campaign's own run, the stale outputs of a failed run, the
  lines a run ends with, its quick exit.

Nothing of the science imports it; the modules the parse reads import no pandas, no pyarrow,
so that the workflow starts fast.
"""
