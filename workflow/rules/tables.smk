# Across samples: the contract's samples.csv and qc.csv, and Tables 3 and 4.


rule tables:
    input:
        summaries=per_sample("results/samples/{sample}.json"),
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
        markdown="results/tables/tables.md",
    log:
        "results/logs/tables.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample_ids=SAMPLE_IDS,
    script:
        "../../scripts/tables.py"
