# Circle fits: the joint axes traced in one sweep (joints/…) or link session (links/…).
# Independent of the world frame, so a new sweep re-fits only itself.


AXES_SETTINGS = Settings(
    "axes",
    code=stage_code("axes"),
    nests=lambda w: campaign(w).config["nests"],
    min_arc_deg=config["min_arc_deg"],
    max_fit_rms=config["max_fit_rms"],
)


rule axes:
    input:
        session=lambda w: ingest_path(w.c, w.key),
        nominal=lambda w: campaign(w).model,
        settings_file=AXES_SETTINGS.file,
    output:
        table=axes_path("{c}", "{key}"),
        residuals=residuals_path("{c}", "{key}"),
        outliers=axes_outliers_path("{c}", "{key}"),
    params:
        **AXES_SETTINGS.params,
    wildcard_constraints:
        key=AXES_KEY,
    priority: CRITICAL_PATH - 1
    log:
        log_path("{c}", "axes", "{key}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
