# One sample's time axis, three stages in one job (a 1000-sample dry run plans one job
# here instead of three): the Arduino log -> calibrated pressure and its events (Pc,
# collapse; cavrheo.pressure), the pressure clock aligned to the movie clock by the
# collapse and the initiation time (cavrheo.alignment), and the growth-law fit, AR turn
# and GVG minimum of R_eff/AR (cavrheo.kinetics). Each stage keeps its own function,
# output files and log. Every reader of one of these files reads all three, so a config
# edit re-runs the same downstream jobs as three rules did; within the job, the other
# two stages (milliseconds each) are recomputed too.


rule timeline:
    input:
        unpack(pressure_input),
        frames="results/frames/{sample}.csv",
        frames_meta="results/frames/{sample}.json",
    output:
        pressure="results/pressure/{sample}.csv",
        pressure_meta="results/pressure/{sample}.json",
        align="results/align/{sample}.json",
        kinetics="results/kinetics/{sample}.json",
    log:
        pressure="results/logs/pressure/{sample}.log",
        align="results/logs/align/{sample}.log",
        kinetics="results/logs/kinetics/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        calibration=config["pressure"],
        override_s=lambda w: ROWS[w.sample].get("clock_offset_s", ""),
        kinetics=config["kinetics"],
    script:
        "../../scripts/timeline.py"
