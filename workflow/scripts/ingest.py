"""Stage ingest: one session of a campaign -> results/<c>/ingest/<key>.parquet."""

from calib import stages

stages.ingest(
    snakemake.input.campaign,
    snakemake.wildcards.key,
    snakemake.output.table,
    snakemake.output.station,
    nests=snakemake.input.get("nests"),
    log=snakemake.log[0],
)
