"""Stage iso_program: results/<c>/model/iso_program_calibrated.csv from the calibrated model."""

from calib import stages

stages.iso_program(
    snakemake.input.model,
    snakemake.output[0],
    iso=snakemake.params.iso,
    log=snakemake.log[0],
)
