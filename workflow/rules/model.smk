# Model update: the parameter table (every parameter) and the calibrated model, after the
# plausibility check; then the ISO validation program the robot runs with the calibrated model.


rule model:
    input:
        unpack(parameter_inputs),
    output:
        model="results/{c}/model/calibrated.yaml",
        parameters="results/{c}/model/parameters.parquet",
    params:
        code=stage_code("model"),
        plausible=config["plausible"],
    priority: CRITICAL_PATH
    log:
        "logs/{c}/model.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)


rule iso_program:
    input:
        model="results/{c}/model/calibrated.yaml",
    output:
        "results/{c}/model/iso_program_calibrated.csv",
    params:
        code=stage_code("iso_program"),
        iso=iso_settings,
    log:
        "logs/{c}/iso_program.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
