"""Stage report: reports/<c>/report.html."""

from calib.report import stages

stages.report(
    snakemake.output[0],
    snakemake.input.campaign,
    {key: list(snakemake.input[key]) for key in snakemake.params.kinds},
    log=snakemake.log[0],
)
