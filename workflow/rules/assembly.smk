# Group 3: where one mechanism is assembled: y_Oi, z_Oi, theta_i (eq. 33–35).


ASSEMBLY_SETTINGS = Settings(
    "assembly",
    code=stage_code("assembly"),
)


rule assembly:
    input:
        joints=lambda w: joints_path(w.c, w.m),
        estimates=lambda w: estimates_path(w.c, w.m),
        nominal=lambda w: campaign(w).model,
        settings_file=ASSEMBLY_SETTINGS.file,
    output:
        stage_path("{c}", "assembly", "{m}"),
    params:
        **ASSEMBLY_SETTINGS.params,
    log:
        log_path("{c}", "assembly", "{m}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
