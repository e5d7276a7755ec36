# Cavitation rheometry across samples: the figures of what each experiment's elastic
# cavitation modulus (from Pc) and viscosity (and shear modulus, where identified) come
# to. The per-sample rheometry runs in the summary job (summary.smk).


rule rheometry_figures:
    input:
        samples="results/samples.csv",
        summary=per_sample("results/manifests/summary/{sample}.json"),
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
