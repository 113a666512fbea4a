# Picked up by snakemake for every run of this workflow (workflow/profiles/default).
# After a kill -9 or a power cut, the jobs that were running leave their outputs marked
# incomplete; re-running them is always safe (their outputs are written atomically, so a
# half-written file never exists), and it is what a plain re-run should do.
rerun-incomplete: true
# The stages' `run:` blocks execute in threads of this process (calib.stages.run_script), so
# pandas, pyarrow and scipy are imported once per run instead of once per job (~1.3 s each);
# without this Snakemake starts a new `python -m snakemake` for every such job.
force-use-threads: true
# Of the ready jobs, the greedy scheduler starts those of the highest priority (common.smk,
# CRITICAL_PATH) at once; the default ILP scheduler spends ~0.1 s solving each round.
scheduler: greedy
# A job re-runs when its inputs are newer than its outputs (mtime), its input files or its
# rule's code changed; its settings are an input file of their own (calib.runtime.settings),
# not Snakemake's params trigger, whose comparison imports pandas in every run (~0.5 s).
rerun-triggers: [mtime, input, code, software-env]
