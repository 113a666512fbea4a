"""Stage uncertainty: the budget and its map -> results/<c>/uncertainty/{budget,map}.parquet."""

from calib import stages

stages.uncertainty(
    snakemake.input.model,
    snakemake.input.parameters,
    snakemake.input.residuals,
    snakemake.input.world,
    list(snakemake.input.sweeps),
    list(snakemake.input.axes),
    list(snakemake.input.axes_residuals),
    list(snakemake.input.iso_sessions),
    list(snakemake.input.stations),
    snakemake.output.budget,
    snakemake.output.map,
    iso=snakemake.params.iso,
    mpe=snakemake.params.mpe,
    lack_of_fit=snakemake.input.lack_of_fit,
    log=snakemake.log[0],
)
