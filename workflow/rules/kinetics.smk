# Growth-law fit of R_eff(t), the AR turn and the GVG minimum, per sample.


rule kinetics:
    input:
        frames="results/frames/{sample}.csv",
        frames_meta="results/frames/{sample}.json",
    output:
        meta="results/kinetics/{sample}.json",
    log:
        "results/logs/kinetics/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        options=config["kinetics"],
    script:
        "../../scripts/kinetics.py"
