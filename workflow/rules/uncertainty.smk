# The uncertainty budget of the calibrated robot (what a calibrated position's U holds: the
# parameters, what the model does not capture, the robot's repeatability, the tracker's
# scale) and its map over the ISO box. Only campaigns with a tool/ session have it: without
# one, groups 5 and 6 are nominal and nothing says how far off they are.


rule uncertainty:
    input:
        unpack(uncertainty_inputs),
    output:
        **uncertainty_paths("{c}"),
    params:
        code=stage_code("uncertainty"),
        iso=lambda w: calib_iso_settings(campaign(w).config),
        mpe=tracker_mpe,
    log:
        "logs/{c}/uncertainty.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


# The hold-out check: every pose of the validate/ sessions (programs of medrue compensate, never
# used in the fit) against the U the budget predicts for it. Only campaigns with validate/.
rule validation:
    input:
        unpack(validation_inputs),
    output:
        "results/{c}/validation.parquet",
    params:
        code=stage_code("validation"),
    log:
        "logs/{c}/validation.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
