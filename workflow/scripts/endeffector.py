"""Stage endeffector: groups 5 and 6 -> results/<c>/endeffector/*.parquet."""

from calib import stages

stages.endeffector(
    snakemake.input.world,
    list(snakemake.input.joints),
    list(snakemake.input.estimates),
    list(snakemake.input.sessions),
    {kind: snakemake.output[kind] for kind in ("parameters", "residuals", "identifiability", "combinations")},
    nominal=snakemake.input.nominal,
    tool_target=snakemake.params.tool_target,
    stations=list(snakemake.input.stations),
    log=snakemake.log[0],
)
