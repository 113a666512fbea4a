"""Stage model: results/<c>/model/calibrated.yaml and parameters.parquet."""

from calib import stages

stages.model(
    snakemake.input.world,
    list(snakemake.input.parameters),
    snakemake.output.model,
    snakemake.output.parameters,
    nominal=snakemake.input.nominal,
    refined=list(snakemake.input.refined),
    maps=list(snakemake.input.maps),
    plausible=snakemake.params.plausible,
    log=snakemake.log[0],
)
