# Figures across samples (in the spirit of the paper's Figs. 2-4 and 6) and the QC
# montage, all annotated for `snakemake --report`.


rule figures:
    input:
        samples="results/samples.csv",
        frames=per_sample("results/frames/{sample}.csv"),
        dynamics=per_sample("results/manifests/dynamics/{sample}.json"),
    output:
        per_sample=report(
            directory("results/figures/samples"),
            patterns=["{sample}_{kind}.png"],
            category="Per sample",
            subcategory="{sample}",
            caption="../report/per_sample.rst",
        ),
        pressure=report(
            "results/figures/pressure_traces.png",
            category="Figures",
            caption="../report/fig_pressure.rst",
        ),
        rate=report(
            "results/figures/pc_gc_tinit_vs_rate.png",
            category="Figures",
            caption="../report/fig_rate.rst",
        ),
        shape=report(
            "results/figures/reff_ar_vs_time.png",
            category="Figures",
            caption="../report/fig_shape.rst",
        ),
        growth=report(
            "results/figures/growth_fits.png",
            category="Figures",
            caption="../report/fig_growth.rst",
        ),
        deborah=report(
            "results/figures/ar_vs_deborah.png",
            category="Figures",
            caption="../report/fig_deborah.rst",
        ),
        stresses=report(
            "results/figures/fe_vs_rp.png",
            category="Figures",
            caption="../report/fig_stresses.rst",
        ),
        truth=report(
            "results/figures/recovered_vs_truth.png",
            category="Figures",
            caption="../report/fig_truth.rst",
        ),
    log:
        "results/logs/figures.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample_ids=SAMPLE_IDS,
        truth_dir=str(DATA_DIR / "truth") if DEMO else "",
    script:
        "../../scripts/figures.py"


rule qc_montage:
    input:
        per_sample("results/qc/{sample}"),
    output:
        report(
            "results/figures/qc_montage.png",
            category="Quality control",
            caption="../report/qc_montage.rst",
        ),
    log:
        "results/logs/qc_montage.log",
    conda:
        "../envs/cavrheo.yaml"
    params:
        sample_ids=SAMPLE_IDS,
    script:
        "../../scripts/qc_montage.py"
