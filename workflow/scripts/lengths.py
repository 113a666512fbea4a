"""Stage lengths of one mechanism -> results/<c>/lengths/<m>.parquet."""

from calib import stages

stages.lengths(
    snakemake.input.joints,
    snakemake.input.estimates,
    snakemake.output[0],
    nominal=snakemake.input.nominal,
    log=snakemake.log[0],
)
