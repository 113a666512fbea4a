"""Stage validation: the hold-out sessions against their predicted U -> results/<c>/validation.parquet."""

from calib import stages

stages.validation(
    snakemake.input.world,
    list(snakemake.input.sessions),
    list(snakemake.input.stations),
    snakemake.input.model,
    snakemake.input.budget,
    snakemake.input.parameters,
    snakemake.output[0],
    log=snakemake.log[0],
)
