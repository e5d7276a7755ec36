# Per-sample scalars that depend on gel constants: Gc, elasto-adhesive and
# elasto-cohesive lengths, Deborah number, R_min. Editing a gel re-runs only this
# and what reads it.


rule summary:
    input:
        frames_meta="results/frames/{sample}.json",
        pressure_meta="results/pressure/{sample}.json",
        align="results/align/{sample}.json",
        kinetics="results/kinetics/{sample}.json",
    output:
        "results/samples/{sample}.json",
    log:
        "results/logs/summary/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        row=sample_row,
        gel=gel_of,
        needle=config["needle"],
        rayleigh_plesset=config["rayleigh_plesset"],
    script:
        "../../scripts/summary.py"
