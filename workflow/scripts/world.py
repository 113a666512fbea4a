"""Stage world: the world frame -> results/<c>/world.parquet."""

from calib import stages

stages.world(
    list(snakemake.input.sessions),
    snakemake.output.table,
    targets=snakemake.params.targets,
    smr_radius=snakemake.params.smr_radius,
    out_outliers=snakemake.output.outliers,
    nominal=snakemake.input.nominal,
    plausible=snakemake.params.plausible,
    stations=list(snakemake.input.stations),
    log=snakemake.log[0],
)
