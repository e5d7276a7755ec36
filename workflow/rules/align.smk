# The Arduino and camera clocks share no origin: align them by the collapse, then
# measure the initiation time on the pressure clock.


rule align:
    input:
        frames="results/frames/{sample}.csv",
        frames_meta="results/frames/{sample}.json",
        pressure_meta="results/pressure/{sample}.json",
    output:
        meta="results/align/{sample}.json",
    log:
        "results/logs/align/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        override_s=lambda w: sample_row(w).get("clock_offset_s", ""),
    script:
        "../../scripts/align.py"
