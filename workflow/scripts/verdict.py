"""Stage verdict: the after-calibration ISO figures against the acceptance -> results/<c>/verdict.parquet."""

from calib import stages

stages.verdict(
    snakemake.output[0],
    campaign=snakemake.input.campaign,
    iso=snakemake.input.get("iso"),
    program=snakemake.input.get("program"),
    runs=list(snakemake.input.get("runs", [])),
    before=list(snakemake.input.get("before", [])),
    acceptance=snakemake.params.acceptance,
    log=snakemake.log[0],
)
