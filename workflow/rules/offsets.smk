# Group 2: the joint offsets of the proximal joints of one mechanism (eq. 31–32).


OFFSETS_SETTINGS = Settings(
    "offsets",
    code=stage_code("offsets"),
)


rule offsets:
    input:
        joints=lambda w: joints_path(w.c, w.m),
        estimates=lambda w: estimates_path(w.c, w.m),
        nominal=lambda w: campaign(w).model,
        settings_file=OFFSETS_SETTINGS.file,
    output:
        stage_path("{c}", "offsets", "{m}"),
    params:
        **OFFSETS_SETTINGS.params,
    log:
        log_path("{c}", "offsets", "{m}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
