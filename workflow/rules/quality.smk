# Every circle fit judged over the whole campaign: its weight and χ² in its joint point, and the
# warnings the report's fit table shows (thresholds stricter than the workflow's own gates).


QUALITY_SETTINGS = Settings(
    "quality",
    code=stage_code("quality"),
)


rule quality:
    input:
        unpack(quality_inputs),
        settings_file=QUALITY_SETTINGS.file,
    output:
        fit_quality_path("{c}"),
    params:
        **QUALITY_SETTINGS.params,
    log:
        log_path("{c}", "quality"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
