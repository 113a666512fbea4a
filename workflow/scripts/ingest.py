"""Stage ingest: one session of a campaign -> results/<c>/ingest/<key>.parquet."""
from calib import stages

stages.ingest(
    snakemake.input.campaign,
    snakemake.wildcards.key,
    snakemake.output[0],
    log=snakemake.log[0],
)
