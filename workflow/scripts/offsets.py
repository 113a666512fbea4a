"""Stage offsets of one mechanism -> results/<c>/offsets/<m>.parquet."""

from calib import stages

stages.offsets(
    snakemake.input.joints,
    snakemake.input.estimates,
    snakemake.output[0],
    nominal=snakemake.input.nominal,
    log=snakemake.log[0],
)
