# Group 1: the world frame Φ_W in the tracker frame and Φ_0 in Φ_W, with covariance, checked
# against the nominal model before anything is built on it.


WORLD_SETTINGS = Settings(
    "world",
    code=stage_code("world"),
    targets=lambda w: campaign(w).config["targets"],
    smr_radius=smr_radius,
    plausible=config["plausible"],
)


rule world:
    input:
        sessions=world_inputs,
        stations=lambda w: [station_path(w.c, k) for k in WORLD_KEYS],
        nominal=lambda w: campaign(w).model,
        settings_file=WORLD_SETTINGS.file,
    output:
        table=world_path("{c}"),
        outliers=world_outliers_path("{c}"),
    params:
        **WORLD_SETTINGS.params,
    priority: CRITICAL_PATH
    log:
        log_path("{c}", "world"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
