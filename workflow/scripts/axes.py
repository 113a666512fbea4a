"""Stage axes: circle fits of one sweep or link session -> results/<c>/axes/<key>{,.residuals}.parquet."""

from calib import stages

stages.axes(
    snakemake.input.session,
    snakemake.output.table,
    snakemake.output.residuals,
    snakemake.output.outliers,
    key=snakemake.wildcards.key,
    nests=snakemake.params.nests,
    nominal=snakemake.input.nominal,
    min_arc_deg=snakemake.params.min_arc_deg,
    max_fit_rms=snakemake.params.max_fit_rms,
    log=snakemake.log[0],
)
