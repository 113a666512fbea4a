"""Stage assembly of one mechanism -> results/<c>/assembly/<m>.parquet."""

from calib import stages

stages.assembly(
    snakemake.input.joints,
    snakemake.input.estimates,
    snakemake.output[0],
    nominal=snakemake.input.nominal,
    log=snakemake.log[0],
)
