# Stage 1: one artifact per session: tracker shots joined to the controller's poses on
# `pose`, in mm and degrees, validated (calib.campaign.read_session), and registered to the
# tracker frame of world/nests by the session's reference shots (calib.identify.stations).


INGEST_SETTINGS = Settings(
    "ingest",
    code=stage_code("ingest"),
)


rule ingest:
    input:
        unpack(ingest_inputs),
        settings_file=INGEST_SETTINGS.file,
    output:
        table=ingest_path("{c}", "{key}"),
        station=station_path("{c}", "{key}"),
    params:
        **INGEST_SETTINGS.params,
    priority: ingest_priority
    log:
        log_path("{c}", "ingest", "{key}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
