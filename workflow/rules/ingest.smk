# Stage 1: one artifact per session: tracker shots joined to the controller's poses on
# `pose`, in mm and degrees, validated (calib.campaign.read_session).


rule ingest:
    input:
        unpack(ingest_inputs),
    output:
        "results/{c}/ingest/{key}.parquet",
    params:
        code=CODE,
    log:
        "logs/{c}/ingest/{key}.log",
    conda:
        "../envs/calib.yaml"
    script:
        "../scripts/ingest.py"
