"""Stage model: results/<c>/model/calibrated.yaml, parameters.parquet, calibrated_37.yaml."""

from calib import stages

stages.model(
    snakemake.input.world,
    list(snakemake.input.parameters),
    snakemake.output.model,
    snakemake.output.parameters,
    snakemake.output.geometric,
    nominal=snakemake.input.nominal,
    refined=list(snakemake.input.refined),
    maps=list(snakemake.input.maps),
    plausible=snakemake.params.plausible,
    iso=snakemake.params.iso,
    log=snakemake.log[0],
)
