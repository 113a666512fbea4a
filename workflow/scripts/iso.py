"""Stage iso: ISO 9283 metrics of one model folder -> results/<c>/iso/<model>{,.shots,.directions}.parquet."""

from calib import stages

stages.iso(
    snakemake.input.world,
    list(snakemake.input.sessions),
    snakemake.output.metrics,
    snakemake.output.shots,
    snakemake.output.directions,
    model=snakemake.wildcards.model,
    stations=list(snakemake.input.stations),
    mpe=snakemake.params.mpe,
    log=snakemake.log[0],
)
