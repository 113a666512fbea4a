# The fleet: each robot's history (the campaigns whose campaign.yaml give the same
# robot_serial) and the index of every campaign and robot (docs/FLEET.md).
#
#   reports/robots/<serial>.html             a robot's history page
#   results/fleet/<serial>.drift.parquet     its changes between successive campaigns
#   results/fleet/<serial>.accuracy.parquet  its ISO figures and verdict per campaign
#   reports/index.html                       every campaign and every robot
#
# <serial> is calib.store.paths.serial_slug(robot_serial): the serial itself when it is a safe
# file name, else a sanitised form with a hash. The robot tables are flat files of
# results/fleet/, not a folder per robot, so that no serial (one named "iso", "joints" …)
# can give a path that matches a campaign artifact's pattern (calib.schemas); and not of
# results/robots/, which calib.runtime.stale would take for the results of a campaign "robots" whose
# reports are reports/robots/ (it would remove a robot page older than another robot's table).
# The helpers (ROBOTS, history_paths, …) are in common.smk, with the others.


HISTORY_SETTINGS = Settings(
    "history",
    code=stage_code("history"),
    templates=FLEET_TEMPLATES,
    serial=lambda wildcards: robot(wildcards)[0],
    campaigns=lambda wildcards: [campaign_files(c) for c in robot(wildcards)[1]],
)


rule history:
    input:
        history_inputs,
        settings_file=HISTORY_SETTINGS.file,
    output:
        **history_paths("{serial}"),
    wildcard_constraints:
        serial=_alternatives(ROBOTS),
    params:
        **HISTORY_SETTINGS.params,
    log:
        log_path("robots", "{serial}"),
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


INDEX_SETTINGS = Settings(
    "index",
    code=stage_code("index"),
    templates=FLEET_TEMPLATES,
    campaigns=[campaign_files(c) for c in FLEET],
    robots=index_robots(),
)


rule index:
    input:
        unpack(index_inputs),
        settings_file=INDEX_SETTINGS.file,
    output:
        INDEX,
    params:
        **INDEX_SETTINGS.params,
    log:
        INDEX_LOG,
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
