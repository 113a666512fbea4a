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
