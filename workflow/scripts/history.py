"""Stage history: a robot's page reports/robots/<serial>.html and its drift and accuracy tables."""

from calib.report.history import history_stage

history_stage(
    snakemake.params.serial,
    snakemake.params.campaigns,
    html_path=snakemake.output.html,
    drift_path=snakemake.output.drift,
    accuracy_path=snakemake.output.accuracy,
    log=snakemake.log[0],
)
