"""Stage world: the world frame -> results/<c>/world.parquet."""

from calib import stages

stages.world(
    list(snakemake.input.sessions),
    snakemake.output.table,
    snakemake.output.outliers,
    targets=snakemake.params.targets,
    smr_radius=snakemake.params.smr_radius,
    nominal=snakemake.input.nominal,
    plausible=snakemake.params.plausible,
    stations=list(snakemake.input.stations),
    log=snakemake.log[0],
)
