# ISO 9283 assessment of the measured ISO runs of one model folder (iso/nominal,
# iso/calibrated): APA, RP, RPA per point in Φ_W with their U (k = 2: the shots, the tracker's
# MPE, the world frame and the sessions' registrations). Depends on the world frame only, not
# on the identified model, so a new sweep does not re-assess.


ISO_SETTINGS = Settings(
    "iso",
    code=stage_code("iso"),
    mpe=tracker_mpe,
)


rule iso:
    input:
        unpack(iso_inputs),
        settings_file=ISO_SETTINGS.file,
    output:
        metrics=iso_path("{c}", "{model}"),
        shots=iso_shots_path("{c}", "{model}"),
        directions=iso_directions_path("{c}", "{model}"),
    params:
        **ISO_SETTINGS.params,
    log:
        log_path("{c}", "iso", "{model}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


# The verdict: the after-calibration figures against campaign.yaml's acceptance (guarded by
# their U unless acceptance.rule is simple), PENDING until the current program is measured:
# a run of an older program (another calibrated model) validates another model.
VERDICT_SETTINGS = Settings(
    "verdict",
    code=stage_code("verdict"),
    acceptance=lambda w: campaign(w).config.get("acceptance") or {},
)


rule verdict:
    input:
        unpack(verdict_inputs),
        settings_file=VERDICT_SETTINGS.file,
    output:
        verdict_path("{c}"),
    params:
        **VERDICT_SETTINGS.params,
    log:
        log_path("{c}", "verdict"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
