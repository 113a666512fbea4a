"""Stage campaign_run: one campaign of a fleet run, its stages in their own Snakemake run -> campaign_run.json."""

from pathlib import Path

from calib.runtime.campaign_jobs import run_campaign

run_campaign(
    name=snakemake.wildcards.c,
    folder=snakemake.params.folder,
    snakefile=Path(snakemake.params.snakefile),
    settings=snakemake.params.settings,
    targets=snakemake.params.targets,
    record=snakemake.output[0],
    outputs=snakemake.params.outputs,
    cores=snakemake.params.cores,
    log=snakemake.log[0],
    code=snakemake.params.stages,
)
