# The end of each sample's chain, two stages in one job (one job a sample instead of
# two in a 1000-sample dry run): the per-sample scalars that depend on gel constants
# (Gc, elasto-adhesive and elasto-cohesive lengths, Deborah number, R_min;
# cavrheo.summary) and the cavitation rheometry (E_nic from Pc, eta and mu from the
# pressure balance, sphericity against the FE; cavrheo.rheometry). Each stage keeps its
# own function and output files (one log). Editing a gel re-runs this job and what reads it
# (tables, figures), not the mechanics; an edit that only the summary reads (a sheet
# row, work_of_fracture_kj_m3) also recomputes the rheometry, and one only the
# rheometry reads also recomputes the summary (milliseconds).


rule summary:
    input:
        **FITTED_MATERIALS,
        segment="results/manifests/segment/{sample}.json",
        dynamics="results/manifests/dynamics/{sample}.json",
    output:
        summary="results/samples/{sample}.json",
        rheometry="results/rheometry/{sample}.json",
        balance="results/rheometry/{sample}_balance.csv",
        sphericity="results/rheometry/{sample}_sphericity.csv",
        manifest="results/manifests/summary/{sample}.json",
    log:
        "results/logs/summary/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample=summary_params,
        needle=config["needle"],
        rayleigh_plesset=config["rayleigh_plesset"],
        outer_radius_mm=config["mechanics"]["outer_radius_mm"],
        rheometry=RHEOMETRY_OPTIONS,
    script:
        "../../scripts/summary.py"
