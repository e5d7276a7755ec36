# Material fits (Tables 1, 2) and closed-form checks of the FE hierarchy. The per-sample
# wall stresses run in the dynamics job (dynamics.smk).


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
