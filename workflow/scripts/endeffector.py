"""Stage endeffector: groups 5 and 6 -> results/<c>/endeffector/*.parquet."""

from calib import stages
from calib.store.paths import ENDEFFECTOR_KINDS

stages.endeffector(
    snakemake.input.world,
    list(snakemake.input.joints),
    list(snakemake.input.estimates),
    list(snakemake.input.sessions),
    {kind: snakemake.output[kind] for kind in ENDEFFECTOR_KINDS},
    nominal=snakemake.input.nominal,
    tool_target=snakemake.params.tool_target,
    stations=list(snakemake.input.stations),
    sweeps=list(snakemake.input.sweeps),
    axes=list(snakemake.input.axes),
    sweep_outliers=list(snakemake.input.sweep_outliers),
    guide=snakemake.input.guide,
    world_outliers=snakemake.input.world_outliers,
    maps=snakemake.params.maps,
    links=list(snakemake.input.links),
    link_outliers=list(snakemake.input.link_outliers),
    nests=snakemake.params.nests,
    log=snakemake.log[0],
)
