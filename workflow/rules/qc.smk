# QC overlay movies: the growth window of each movie with the outline, the fitted ellipse
# and the frame quality drawn (results/qc/{sample}.mp4, beside the QC frames folder).


rule qc_movie:
    input:
        unpack(qc_movie_input),
    output:
        movie=report(
            "results/qc/{sample}.mp4",
            category="Quality control",
            subcategory="QC movies",
            labels={"sample": "{sample}"},
            caption="../report/qc_movie.rst",
        ),
    log:
        "results/logs/qc_movie/{sample}.log",
    conda:
        "../envs/cavrheo.yaml"
    threads: 1
    params:
        fps=sample_fps,
        um_per_px=sample_um_per_px,
        options=QC_MOVIE,
    script:
        "../../scripts/qc_movie.py"
