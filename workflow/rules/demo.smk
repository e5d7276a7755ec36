# The embedded demo dataset: synthetic movies, Arduino logs and material curves with
# their ground truth, generated deterministically from config["demo"]["seed"].
# Only defined when no data_dir is given, so a lab folder is never written to.

if DEMO:

    rule demo_sample:
        output:
            movie=f"{DATA_DIR}/movies/{{sample}}.mp4",
            pressure=f"{DATA_DIR}/pressure/{{sample}}.txt",
            truth=f"{DATA_DIR}/truth/samples/{{sample}}.json",
            truth_frames=f"{DATA_DIR}/truth/frames/{{sample}}.csv",
        log:
            "results/logs/demo/{sample}.log",
        conda:
            "../envs/cavrheo.yaml"
        params:
            row=sample_row,
            seed=config["demo"]["seed"],
            width_px=config["demo"]["width_px"],
            height_px=config["demo"]["height_px"],
            codec=config["demo"]["codec"],
            crf=config["demo"]["crf"],
            ve_roughness_rms=config["demo"]["ve_roughness_rms"],
            pressure_model=config["demo"].get("pressure_model", "ramp"),
        script:
            "../../scripts/demo_sample.py"

    rule demo_sheet:
        output:
            samples=f"{DATA_DIR}/samples.tsv",
            materials=f"{DATA_DIR}/materials.tsv",
            truth_materials=f"{DATA_DIR}/truth/materials.json",
        log:
            "results/logs/demo/sheet.log",
        conda:
            "../envs/cavrheo.yaml"
        params:
            rows=[row for row in SAMPLES.to_dict("records")],
            seed=config["demo"]["seed"],
        script:
            "../../scripts/demo_sheet.py"
