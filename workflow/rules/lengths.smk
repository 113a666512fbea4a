# Group 4: the link lengths of one mechanism, between joint axes.


LENGTHS_SETTINGS = Settings(
    "lengths",
    code=stage_code("lengths"),
)


rule lengths:
    input:
        joints=lambda w: joints_path(w.c, w.m),
        estimates=lambda w: estimates_path(w.c, w.m),
        nominal=lambda w: campaign(w).model,
        settings_file=LENGTHS_SETTINGS.file,
    output:
        stage_path("{c}", "lengths", "{m}"),
    params:
        **LENGTHS_SETTINGS.params,
    log:
        log_path("{c}", "lengths", "{m}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
