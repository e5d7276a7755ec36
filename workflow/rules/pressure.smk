# Arduino serial logs -> calibrated gauge pressure and its events (Pc, collapse).


rule pressure:
    input:
        unpack(pressure_input),
    output:
        table="results/pressure/{sample}.csv",
        meta="results/pressure/{sample}.json",
    log:
        "results/logs/pressure/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        calibration=config["pressure"],
    script:
        "../../scripts/pressure.py"
