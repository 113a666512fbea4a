# Joint points A…E of one mechanism in Φ_0, combined over all its sweeps and link sessions.


JOINTS_SETTINGS = Settings(
    "joints",
    code=stage_code("joints"),
    max_chi2=config["max_chi2"],
    nests=lambda w: campaign(w).config["nests"][w.m],
)


rule joints:
    input:
        unpack(mechanism_axes),
        settings_file=JOINTS_SETTINGS.file,
    output:
        table=joints_path("{c}", "{m}"),
        estimates=estimates_path("{c}", "{m}"),
    params:
        **JOINTS_SETTINGS.params,
    priority: CRITICAL_PATH
    log:
        log_path("{c}", "joints", "{m}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
