"""Stage world: the world frame -> results/<c>/world.parquet."""
from calib import stages

stages.world(
    list(snakemake.input.sessions),
    snakemake.output[0],
    targets=snakemake.params.targets,
    smr_radius=snakemake.params.smr_radius,
    log=snakemake.log[0],
)
