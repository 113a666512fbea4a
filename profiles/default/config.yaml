# Picked up by snakemake for every run of this workflow (workflow/profiles/default).
# After a kill -9 or a power cut, the jobs that were running leave their outputs marked
# incomplete; re-running them is always safe (their outputs are written atomically, so a
# half-written file never exists), and it is what a plain re-run should do.
rerun-incomplete: true
