# The HTML report and the Rerun recording of a campaign, and a target for the results only.


# Every results/ artifact, without the report and the recording: snakemake all_results
rule all_results:
    localrule: True
    input:
        [f for c in CAMPAIGNS for f in all_results(c)],


rule report:
    input:
        unpack(report_inputs),
    output:
        "reports/{c}/report.html",
    params:
        code=stage_code("report"),
        kinds=REPORT_KEYS,
    priority: CRITICAL_PATH
    log:
        "logs/{c}/report.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


rule rerun:
    input:
        unpack(report_inputs),
    output:
        "reports/{c}/campaign.rrd",
    params:
        code=stage_code("rerun"),
        kinds=REPORT_KEYS,
    log:
        "logs/{c}/rerun.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
