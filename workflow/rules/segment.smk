# Movies -> per-frame bubble outline measures (contract: results/frames/{sample}.csv).


rule segment:
    input:
        movie=movie_path,
    output:
        frames="results/frames/{sample}.csv",
        meta="results/frames/{sample}.json",
        qc=directory("results/qc/{sample}"),
        outlines="results/outlines/{sample}.npz",
        manifest="results/manifests/segment/{sample}.json",
    log:
        "results/logs/segment/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    threads: 1
    params:
        sample=segment_params,
        options=config["segment"],
    script:
        "../../scripts/segment.py"
