# Group 4: the link lengths of one mechanism, between joint axes.


rule lengths:
    input:
        joints=lambda w: joints_path(w.c, w.m),
        estimates=lambda w: estimates_path(w.c, w.m),
        nominal=lambda w: campaign(w).model,
    output:
        "results/{c}/lengths/{m}.parquet",
    params:
        code=stage_code("lengths"),
    log:
        "logs/{c}/lengths/{m}.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
