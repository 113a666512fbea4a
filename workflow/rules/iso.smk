# ISO 9283 assessment of the measured ISO runs of one model folder (iso/nominal,
# iso/calibrated): APA, RP, RPA per point in Φ_W. Depends on the world frame only, not on
# the identified model, so a new sweep does not re-assess.


rule iso:
    input:
        unpack(iso_inputs),
    output:
        "results/{c}/iso/{model}.parquet",
    params:
        code=stage_code("iso"),
    log:
        "logs/{c}/iso/{model}.log",
    run:
        run_script(stage_script(rule), input, output, params, wildcards, log)
