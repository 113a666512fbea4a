# Model update: the parameter table (every parameter) and the calibrated model, after the
# plausibility check, and the best 37 parameters for a controller without error maps; then
# the ISO validation program the robot runs with the calibrated model.


MODEL_SETTINGS = Settings(
    "model",
    code=stage_code("model"),
    plausible=config["plausible"],
    iso=lambda w: calib_iso_settings(campaign(w).config),
)


rule model:
    input:
        unpack(parameter_inputs),
        settings_file=MODEL_SETTINGS.file,
    output:
        **model_paths("{c}"),
    params:
        **MODEL_SETTINGS.params,
    priority: CRITICAL_PATH
    log:
        log_path("{c}", "model"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


ISO_PROGRAM_SETTINGS = Settings(
    "iso_program",
    code=stage_code("iso_program"),
    iso=iso_settings,
)


rule iso_program:
    input:
        model=model_paths("{c}")["model"],
        settings_file=ISO_PROGRAM_SETTINGS.file,
    output:
        program_path("{c}"),
    params:
        **ISO_PROGRAM_SETTINGS.params,
    log:
        log_path("{c}", "iso_program"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
