# QC overlay movies: the growth window of each movie with the outline, the fitted ellipse
# and the frame quality drawn (results/qc/{sample}.mp4, beside the QC frames folder).


rule qc_movie:
    input:
        movie=movie_path,
        segment="results/manifests/segment/{sample}.json",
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
        camera=camera,
        options=QC_MOVIE,
    script:
        "../../scripts/qc_movie.py"
