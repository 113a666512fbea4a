# The uncertainty budget of the calibrated robot (what a calibrated position's U holds: the
# parameters, what the model does not capture, the robot's repeatability, the tracker's
# scale) and its map over the ISO box. Only campaigns with a tool/ session have it: without
# one, groups 5 and 6 are nominal and nothing says how far off they are.


UNCERTAINTY_SETTINGS = Settings(
    "uncertainty",
    code=stage_code("uncertainty"),
    iso=lambda w: calib_iso_settings(campaign(w).config),
    mpe=tracker_mpe,
)


rule uncertainty:
    input:
        unpack(uncertainty_inputs),
        settings_file=UNCERTAINTY_SETTINGS.file,
    output:
        **uncertainty_paths("{c}"),
    params:
        **UNCERTAINTY_SETTINGS.params,
    log:
        log_path("{c}", "uncertainty"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


# The hold-out check: every pose of the validate/ sessions (programs of medrue compensate, never
# used in the fit) against the U the budget predicts for it. Only campaigns with validate/.
VALIDATION_SETTINGS = Settings(
    "validation",
    code=stage_code("validation"),
)


rule validation:
    input:
        unpack(validation_inputs),
        settings_file=VALIDATION_SETTINGS.file,
    output:
        validation_path("{c}"),
    params:
        **VALIDATION_SETTINGS.params,
    log:
        log_path("{c}", "validation"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
