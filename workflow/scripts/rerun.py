"""Stage rerun: the Rerun recording reports/<c>/campaign.rrd."""

from calib.report import stages

stages.recording(
    snakemake.output[0],
    snakemake.input.campaign,
    {key: list(snakemake.input[key]) for key in snakemake.params.kinds},
    log=snakemake.log[0],
)
