# The HTML report and the Rerun recording of a campaign, and a target for the results only.


# Every results/ artifact, without the report and the recording: snakemake all_results
rule all_results:
    localrule: True
    input:
        [f for c in CAMPAIGNS for f in all_results(c)],


REPORT_SETTINGS = Settings(
    "report",
    code=stage_code("report"),
    kinds=REPORT_KEYS,
)


rule report:
    input:
        unpack(report_inputs),
        settings_file=REPORT_SETTINGS.file,
    output:
        report_paths("{c}")["html"],
    params:
        **REPORT_SETTINGS.params,
    priority: CRITICAL_PATH
    log:
        log_path("{c}", "report"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


RERUN_SETTINGS = Settings(
    "rerun",
    code=stage_code("rerun"),
    kinds=REPORT_KEYS,
)


rule rerun:
    input:
        unpack(report_inputs),
        settings_file=RERUN_SETTINGS.file,
    output:
        report_paths("{c}")["rrd"],
    params:
        **RERUN_SETTINGS.params,
    log:
        log_path("{c}", "rerun"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log, thread_slot=False)
