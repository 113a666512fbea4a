# Joint points A…E of one mechanism in Φ_0, combined over all its sweeps and link sessions.


rule joints:
    input:
        unpack(mechanism_axes),
    output:
        table="results/{c}/joints/{m}.parquet",
        estimates="results/{c}/joints/{m}.estimates.parquet",
    params:
        code=stage_code("joints"),
        max_chi2=config["max_chi2"],
        nests=lambda w: campaign(w).config["nests"][w.m],
    priority: CRITICAL_PATH
    log:
        "logs/{c}/joints/{m}.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
