"""Stage index: reports/index.html, every campaign and every robot."""

from calib.report.history import index_stage

index_stage(snakemake.output[0], snakemake.params.campaigns, snakemake.params.robots, log=snakemake.log[0])
