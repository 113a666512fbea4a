# A campaign as one job of a run of many campaigns (CAMPAIGN_JOBS, common.smk): it runs the
# campaign's stages in a Snakemake run of its own, with the same workflow, folders and caches
# as `snakemake --config campaign=<folder>` (calib.runtime.campaign_jobs), and ends with its record.
# Re-run when a file of the campaign folder changes (tree: the stat of each), when any stage's
# code or the settings change, or when the record is gone; the campaign's own run then re-makes
# only what that touches.


CAMPAIGN_RUN_SETTINGS = Settings(
    "campaign_run",
    code=stage_code("campaign_run"),
    stages=all_stage_codes(),
    tree=lambda w: CAMPAIGN_TREES[os.path.abspath(campaign(w).folder)],
    folder=lambda w: campaign(w).folder,
    settings=campaign_settings(config),
    targets=lambda w: campaign_targets(w.c),
    outputs=lambda w: [*report_paths(w.c).values(), model_paths(w.c)["parameters"]],
    snakefile=str(PROJECT / "Snakefile"),
    cores=1,
)


rule campaign_run:
    input:
        campaign=lambda w: campaign(w).campaign_yaml,
        model=lambda w: campaign(w).model,
        settings_file=CAMPAIGN_RUN_SETTINGS.file,
    output:
        campaign_record("{c}"),
    params:
        **CAMPAIGN_RUN_SETTINGS.params,
    log:
        log_path("{c}", "campaign"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
