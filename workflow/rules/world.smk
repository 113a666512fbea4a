# Group 1: the world frame Φ_W in the tracker frame and Φ_0 in Φ_W, with covariance.


rule world:
    input:
        sessions=world_inputs,
    output:
        "results/{c}/world.parquet",
    params:
        code=CODE,
        targets=lambda w: campaign(w).config["targets"],
        smr_radius=smr_radius,
    log:
        "logs/{c}/world.log",
    conda:
        "../envs/calib.yaml"
    script:
        "../scripts/world.py"
