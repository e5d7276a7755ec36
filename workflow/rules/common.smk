# Validation of the config and the sample sheets, and the small input helpers.
# No science here: everything that computes lives in src/cavrheo/.

import inspect
from pathlib import Path

from snakemake.common import overwrite_function_params
from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from cavrheo import validate as checks

validate(config, schema="../schemas/config.schema.yaml")

DEMO = config["data_dir"] == ""
DATA_DIR = Path(config["demo"]["dir"] if DEMO else config["data_dir"])
RESULTS = Path("results")


def _demo_sheet():
    from cavrheo.synth import demo_sample_table

    demo = config["demo"]
    table = demo_sample_table(
        gels=tuple(demo["gels"]),
        rates_ul_min=tuple(demo["rates_ul_min"]),
        batches=tuple(demo["batches"]),
        width_px=demo["width_px"],
    )
    return table.astype(str).replace({"nan": "", "None": ""})


def _load_samples():
    sheet_path = DATA_DIR / "samples.tsv"
    try:
        checks.check_gel_config(config["gels"])
        raw = _demo_sheet() if DEMO else checks.read_sheet(sheet_path)
        sheet = checks.check_sample_sheet(
            raw,
            path=sheet_path,
            gels=config["gels"],
            data_dir=DATA_DIR,
            check_files=not DEMO,
        )
        sheet = checks.select_samples(sheet, config["only_samples"])
    except checks.SheetError as err:
        raise WorkflowError(f"Invalid input, nothing was run:\n{err}") from None
    # The schema sets no defaults: set_default=False validates every row with one
    # validator instead of building one a row.
    validate(sheet, schema="../schemas/samples.schema.yaml", set_default=False)
    return sheet.set_index("sample", drop=False)


def _load_materials():
    path = DATA_DIR / "materials.tsv"
    if DEMO:
        return True
    if not path.is_file():
        return False
    try:
        table = checks.check_materials_sheet(
            checks.read_sheet(path), path=path, gels=config["gels"], data_dir=DATA_DIR
        )
    except checks.SheetError as err:
        raise WorkflowError(f"Invalid input, nothing was run:\n{err}") from None
    validate(table, schema="../schemas/materials.schema.yaml")
    return True


# QC movie options with their defaults (a config without a qc: section still runs).
QC_MOVIE = {
    "movie": True,
    "margin_frames": 6,
    "max_width_px": 640,
    "crf": 26,
    "fps": 24,
    **config.get("qc", {}),
}
SAMPLES = _load_samples()
HAS_MATERIALS = _load_materials()
SAMPLE_IDS = list(SAMPLES.index)
# Plain per-sample records: the input and params functions below run once per job
# (4 jobs a sample), and a dict lookup costs a microsecond where SAMPLES.loc costs
# ~0.1 ms (a 1000-sample dry run spent seconds in .loc).
ROWS = {row["sample"]: row for row in SAMPLES.to_dict("records")}


# Exactly the sheet's ids (as a prefix tree: linear-time matching). A pattern admitting
# any id let the QC frames folder results/qc/{sample} claim results/qc/s1.mp4 for a
# sample "s1.mp4": one InputFunctionException warning per sample in every dry run.
wildcard_constraints:
    sample=checks.id_pattern(SAMPLE_IDS),


def per_job(func):
    """Record ``func``'s signature once: Snakemake inspects an input, params or
    resources function's signature at every call (two ``inspect.signature`` calls a
    job and function: 14,000 in a 1000-sample dry run) unless it was given with
    ``snakemake.common.overwrite_function_params``, as Snakemake's own wrappers
    (``subpath``, ``as_py_module``) do."""
    overwrite_function_params(func, inspect.signature(func).parameters)
    return func


@per_job
def sample_row(wildcards):
    """The sample sheet row as plain values (NaN for empty numbers)."""
    return dict(ROWS[wildcards.sample])


@per_job
def movie_path(wildcards):
    return str(DATA_DIR / ROWS[wildcards.sample]["movie"])


@per_job
def pressure_input(wildcards):
    log = ROWS[wildcards.sample]["pressure"]
    return {"log": str(DATA_DIR / log)} if log else {}


# Per-sample params: one function a rule returning all of that sample's values (each
# params function costs every job of a dry run an inspect.signature call; the params
# trigger compares a job's params as a whole, so one dict re-runs exactly as several).
def _camera(row):
    fps, scale = row["fps"], row["um_per_px"]
    return {
        "fps": float(fps) if fps == fps else float(config["camera"]["fps"]),
        "um_per_px": (
            float(scale) if scale == scale else float(config["camera"]["um_per_px"])
        ),
    }


@per_job
def camera(wildcards):
    """Frame rate (frames/s) and image scale (um/px): the sheet's, else the config's."""
    return _camera(ROWS[wildcards.sample])


@per_job
def segment_params(wildcards):
    """The camera values and the sheet's onset_frame/end_frame/roi_px overrides."""
    row = sample_row(wildcards)
    return {**_camera(row), "overrides": checks.segment_overrides(row)}


def gel_of(wildcards):
    return config["gels"][ROWS[wildcards.sample]["gel"]]


@per_job
def dynamics_params(wildcards):
    """The sheet's clock offset, the gel's name and only the gel values the mechanics
    use (so editing E does not re-run them)."""
    row = ROWS[wildcards.sample]
    gel = config["gels"][row["gel"]]
    keys = (
        "c10_kpa",
        "viscosity_pa_s",
        "surface_tension_n_m",
        "density_kg_m3",
        "prony",
    )
    return {
        "override_s": row.get("clock_offset_s", ""),
        "gel": row["gel"],
        "material": {key: gel.get(key) for key in keys},
    }


@per_job
def summary_params(wildcards):
    """The sheet row and the gel's values (the summary and the rheometry read them)."""
    return {"row": sample_row(wildcards), "gel": gel_of(wildcards)}


# The same for every sample: plain paths, no input function to call per job.
FITTED_MATERIALS = (
    {"fitted": "results/materials/fitted.json"}
    if config["mechanics"]["use_fitted_materials"] and HAS_MATERIALS
    else {}
)


def _rheometry_options():
    from cavrheo.rheometry import check_options

    try:
        return check_options(config["rheometry"])
    except ValueError as err:
        raise WorkflowError(f"Invalid config, nothing was run:\n{err}") from None


RHEOMETRY_OPTIONS = _rheometry_options()


def per_sample(pattern):
    # str.format, not expand(): 12 calls x 1000 samples at every start-up.
    return [pattern.format(sample=sample) for sample in SAMPLE_IDS]


def final_outputs():
    outputs = [
        "results/samples.csv",
        "results/qc.csv",
        "results/tables/table3.csv",
        "results/tables/table4.csv",
        "results/tables/verification.csv",
        "results/tables/table5.csv",
        *rules.figures.output,
        *rules.rheometry_figures.output,
        *rules.qc_montage.output,
    ]
    # Every per-sample contract file is a target, so deleting one (say a frames CSV)
    # re-runs its producer and, through it, the rest of that sample's chain: Snakemake
    # does not redo a missing file that is only an input of jobs that are up to date.
    for pattern in ("frames", "pressure", "mechanics"):
        outputs += per_sample(f"results/{pattern}/{{sample}}.csv")
    if QC_MOVIE["movie"]:
        outputs += per_sample("results/qc/{sample}.mp4")
    if HAS_MATERIALS:
        outputs += ["results/tables/table1.csv", "results/tables/table2.csv"]
    return outputs
