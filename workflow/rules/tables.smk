# Across samples: the contract's samples.csv and qc.csv, Tables 3 and 4, and Table 5
# (cavitation rheometry).


rule tables:
    input:
        summary=per_sample("results/manifests/summary/{sample}.json"),
        mechanics=per_sample("results/mechanics/{sample}.json"),
    output:
        samples=report(
            "results/samples.csv", category="Tables", caption="../report/samples.rst"
        ),
        qc=report("results/qc.csv", category="Tables", caption="../report/qc.rst"),
        table3=report(
            "results/tables/table3.csv",
            category="Tables",
            caption="../report/table3.rst",
        ),
        table4=report(
            "results/tables/table4.csv",
            category="Tables",
            caption="../report/table4.rst",
        ),
        table5=report(
            "results/tables/table5.csv",
            category="Tables",
            caption="../report/table5.rst",
        ),
        markdown="results/tables/tables.md",
    log:
        "results/logs/tables.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample_ids=SAMPLE_IDS,
    script:
        "../../scripts/tables.py"
