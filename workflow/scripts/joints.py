"""Stage joints: joint points of one mechanism -> results/<c>/joints/<m>{,.estimates}.parquet."""

from calib import stages

stages.joints(
    snakemake.input.world,
    list(snakemake.input.axes),
    list(snakemake.input.residuals),
    snakemake.output.table,
    snakemake.output.estimates,
    mechanism=snakemake.wildcards.m,
    nominal=snakemake.input.nominal,
    max_chi2=snakemake.params.max_chi2,
    stations=list(snakemake.input.stations),
    nests=snakemake.params.nests,
    log=snakemake.log[0],
)
