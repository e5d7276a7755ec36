# Cavitation rheometry: each experiment's elastic cavitation modulus (from Pc) and its
# viscosity (and shear modulus, where identified) from the pressure balance of the
# growing bubble; the across-sample figures of what it finds.


rule rheometry:
    input:
        unpack(fitted_materials_input),
        pressure="results/pressure/{sample}.csv",
        pressure_meta="results/pressure/{sample}.json",
        kinetics="results/kinetics/{sample}.json",
        align="results/align/{sample}.json",
        frames="results/frames/{sample}.csv",
        mechanics="results/mechanics/{sample}.csv",
    output:
        meta="results/rheometry/{sample}.json",
        balance="results/rheometry/{sample}_balance.csv",
        sphericity="results/rheometry/{sample}_sphericity.csv",
    log:
        "results/logs/rheometry/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        gel_name=lambda w: ROWS[w.sample]["gel"],
        gel=rheometry_gel,
        needle_radius_um=config["needle"]["inner_radius_um"],
        outer_radius_mm=config["mechanics"]["outer_radius_mm"],
        options=RHEOMETRY_OPTIONS,
    script:
        "../../scripts/rheometry.py"


rule rheometry_figures:
    input:
        samples="results/samples.csv",
        balance=per_sample("results/rheometry/{sample}_balance.csv"),
        sphericity=per_sample("results/rheometry/{sample}_sphericity.csv"),
    output:
        rate=report(
            "results/figures/rheometry_vs_rate.png",
            category="Figures",
            caption="../report/fig_rheometry.rst",
        ),
        closure=report(
            "results/figures/balance_closure.png",
            category="Figures",
            caption="../report/fig_closure.rst",
        ),
        sphericity=report(
            "results/figures/sphere_vs_axisym.png",
            category="Figures",
            caption="../report/fig_sphericity.rst",
        ),
    log:
        "results/logs/rheometry_figures.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample_ids=SAMPLE_IDS,
        references={
            gel: {
                "e_kpa": values["youngs_modulus_kpa"],
                "eta_pa_s": values["viscosity_pa_s"],
            }
            for gel, values in config["gels"].items()
        },
        ar_threshold=RHEOMETRY_OPTIONS["ar_threshold"],
    script:
        "../../scripts/rheometry_figures.py"
