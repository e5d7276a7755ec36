# One sample's dynamics, four stages in one job (a 1000-sample dry run plans one job
# here instead of four; each stage keeps its own cavrheo function and output files):
#   pressure    the Arduino log -> calibrated pressure and its events (Pc, collapse)
#   align       the pressure clock aligned to the movie clock by the collapse; t_init
#   kinetics    growth-law fit, AR turn and GVG minimum of R_eff/AR
#   mechanics   wall stresses: Rayleigh-Plesset terms against the chosen level
#               (closed form, 1D FE, 2D axisymmetric FE), with the measured pressure
# Every reader of a pressure, align or kinetics file also reads the mechanics (or
# what it feeds), and the mechanics read all three: a config edit re-runs the same
# downstream jobs as four rules did. Within the job, an edit that only the mechanics
# read also recomputes the other three stages (milliseconds).


rule dynamics:
    input:
        unpack(pressure_input),
        **FITTED_MATERIALS,
        frames="results/frames/{sample}.csv",
        frames_meta="results/frames/{sample}.json",
    output:
        pressure="results/pressure/{sample}.csv",
        pressure_meta="results/pressure/{sample}.json",
        align="results/align/{sample}.json",
        kinetics="results/kinetics/{sample}.json",
        mechanics="results/mechanics/{sample}.csv",
        mechanics_meta="results/mechanics/{sample}.json",
        manifest="results/manifests/dynamics/{sample}.json",
    log:
        "results/logs/dynamics/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        calibration=config["pressure"],
        sample=dynamics_params,
        kinetics=config["kinetics"],
        mechanics=config["mechanics"],
        rayleigh_plesset=config["rayleigh_plesset"],
    script:
        "../../scripts/dynamics.py"
