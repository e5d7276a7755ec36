# Material fits (Tables 1, 2), closed-form checks of the FE hierarchy, and per-sample
# wall stresses: Rayleigh-Plesset terms against the chosen mechanics level.


rule materials:
    input:
        sheet=f"{DATA_DIR}/materials.tsv",
    output:
        table1="results/tables/table1.csv",
        table2="results/tables/table2.csv",
        fitted="results/materials/fitted.json",
        figure=report(
            "results/figures/materials.png",
            category="Materials",
            caption="../report/materials.rst",
        ),
    log:
        "results/logs/materials.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        data_dir=lambda wildcards, input: str(Path(input.sheet).parent),
        held_strain=config["materials"]["held_strain"],
    script:
        "../../scripts/materials.py"


rule verification:
    output:
        report(
            "results/tables/verification.csv",
            category="Verification",
            caption="../report/verification.rst",
        ),
    log:
        "results/logs/verification.log",
    benchmark:
        "results/benchmarks/rules/verification.tsv"
    conda:
        "../envs/cavrheo.yaml"
    params:
        outer_radius_mm=config["mechanics"]["outer_radius_mm"],
    script:
        "../../scripts/verification.py"


rule mechanics:
    input:
        **FITTED_MATERIALS,
        frames="results/frames/{sample}.csv",
        kinetics="results/kinetics/{sample}.json",
        align="results/align/{sample}.json",
        pressure="results/pressure/{sample}.csv",
    output:
        table="results/mechanics/{sample}.csv",
        meta="results/mechanics/{sample}.json",
    log:
        "results/logs/mechanics/{sample}.log",
    benchmark:
        "results/benchmarks/rules/mechanics/{sample}.tsv"
    conda:
        "../envs/cavrheo.yaml"
    params:
        gel=lambda w: ROWS[w.sample]["gel"],
        material=mechanics_material,
        options=config["mechanics"],
        rayleigh_plesset=config["rayleigh_plesset"],
    script:
        "../../scripts/mechanics.py"
