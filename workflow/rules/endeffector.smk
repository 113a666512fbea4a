# Groups 5 and 6: the tool, the carriage and the guide's backlash, fitted to the tool SMR's
# shots of every tool/ session with groups 1–4 held at their direct values. Only campaigns
# with a tool/ session have this job; without one, groups 5 and 6 stay nominal.


ENDEFFECTOR_SETTINGS = Settings(
    "endeffector",
    code=stage_code("endeffector"),
    tool_target=lambda w: campaign(w).config["targets"]["tool"],
    maps=config["error_maps"],
    nests=lambda w: campaign(w).config["nests"],
)


rule endeffector:
    input:
        unpack(endeffector_inputs),
        settings_file=ENDEFFECTOR_SETTINGS.file,
    output:
        **endeffector_paths("{c}"),
    params:
        **ENDEFFECTOR_SETTINGS.params,
    priority: CRITICAL_PATH
    log:
        log_path("{c}", "endeffector"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
