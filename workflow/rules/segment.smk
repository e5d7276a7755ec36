# Movies -> per-frame bubble outline measures (contract: results/frames/{sample}.csv).


rule segment:
    input:
        movie=movie_path,
    output:
        frames="results/frames/{sample}.csv",
        meta="results/frames/{sample}.json",
        qc=directory("results/qc/{sample}"),
        outlines="results/outlines/{sample}.npz",
    log:
        "results/logs/segment/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    threads: 1
    params:
        fps=sample_fps,
        um_per_px=sample_um_per_px,
        options=config["segment"],
        overrides=lambda w: checks.segment_overrides(sample_row(w)),
    script:
        "../../scripts/segment.py"
