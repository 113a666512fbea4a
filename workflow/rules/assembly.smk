# Group 3: where one mechanism is assembled: y_Oi, z_Oi, theta_i (eq. 33–35).


rule assembly:
    input:
        joints=lambda w: joints_path(w.c, w.m),
        estimates=lambda w: estimates_path(w.c, w.m),
        nominal=lambda w: campaign(w).model,
    output:
        "results/{c}/assembly/{m}.parquet",
    params:
        code=stage_code("assembly"),
    log:
        "logs/{c}/assembly/{m}.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
