# MedRUE calibration workflow: raw laser-tracker campaign -> cached Parquet stages -> report.
# Rules live in workflow/rules/ (one file per stage); see docs/PIPELINE.md.
from snakemake.utils import validate


configfile: "config/config.yaml"


validate(config, "workflow/schemas/config.schema.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/ingest.smk"
include: "workflow/rules/world.smk"
include: "workflow/rules/axes.smk"
include: "workflow/rules/joints.smk"
include: "workflow/rules/quality.smk"
include: "workflow/rules/offsets.smk"
include: "workflow/rules/assembly.smk"
include: "workflow/rules/lengths.smk"
include: "workflow/rules/endeffector.smk"
include: "workflow/rules/model.smk"
include: "workflow/rules/uncertainty.smk"
include: "workflow/rules/iso.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/fleet.smk"
include: "workflow/rules/campaign.smk"


# The default target: every campaign's report, recording and results/ artifacts (in a run
# of many campaigns, every campaign's job, which makes them: CAMPAIGN_JOBS), and the fleet's
# pages. (Here, not in an included file: snakemake takes the default target from the main file.)
rule all:
    default_target: True
    localrule: True
    input:
        [campaign_record(c) for c in CAMPAIGNS] if CAMPAIGN_JOBS else [],
        [] if CAMPAIGN_JOBS else [f for c in CAMPAIGNS for f in report_paths(c).values()],
        [] if CAMPAIGN_JOBS else [f for c in CAMPAIGNS for f in all_results(c)],
        fleet_paths(),


onstart:
    record_campaigns()
    start_stage_processes()


# A run with nothing to do calls neither handler below: the logger (--logger medrue) calls this
# instead, so that a no-op run too ends with every campaign's verdict line.
try:
    from snakemake_logger_plugin_medrue import on_nothing_to_do
except ImportError:  # snakemake without the project's logger: its own words only
    pass
else:
    on_nothing_to_do(lambda: print("\n".join(run_summary())))


# A failed run leaves the outputs it did not get to as they were; next to changed inputs they
# would look current. Remove every output whose inputs have changed since it was made. Then
# the summary of every campaign: with --keep-going the others went on, and it says how each
# ended (done, failed at which stage with which log, not run).
onerror:
    from calib.runtime.stale import describe, remove_stale

    # a run of one campaign looks at its own outputs only: in a run of many campaigns, each
    # campaign's job is such a run, and the others' may be half-way at the same time
    only = list(CAMPAIGNS) if config["campaign"] else None
    message = describe(remove_stale(Path.cwd(), only), Path.cwd())
    if message:
        print(message, file=sys.stderr)
    print("\n".join(run_summary()), file=sys.stderr)
    end_of_run()


# Every run that did something ends with its campaigns' figures, verdict and where to look.
onsuccess:
    print("\n".join(run_summary()))
    end_of_run()
