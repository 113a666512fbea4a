"""Stage quality: every circle fit judged over the campaign -> results/<c>/fit_quality.parquet."""

from calib import stages

stages.quality(
    list(snakemake.input.axes),
    list(snakemake.input.estimates),
    snakemake.output[0],
    log=snakemake.log[0],
)
