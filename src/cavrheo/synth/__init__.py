"""The embedded demo generator: synthetic experiments with known ground truth.

Nothing in the production pipeline imports this package; the workflow's ``demo`` stage and
the tests and benchmarks do.

- :mod:`cavrheo.synth.dataset`: the demo dataset (sample truths, sheet, movies, truth files).
- :mod:`cavrheo.synth.scene`: the optical model of one frame (bubble lens, needle, noise).
- :mod:`cavrheo.synth.pressure`: Arduino pressure logs.
- :mod:`cavrheo.synth.materials`: compression and relaxation curves.
"""

from cavrheo.synth.dataset import (
    BATCHES,
    FPS,
    GELS,
    RATES_UL_MIN,
    TABLE3_PC_KPA,
    TABLE4,
    VE_ROUGHNESS_RMS,
    SampleTruth,
    SceneVariant,
    aspect_ratio,
    demo_sample_table,
    ellipse_at,
    frame_truth_table,
    gvg_min_time_ms,
    iter_sample_frames,
    r_eff_mm,
    sample_record,
    sample_truth,
    semi_axes_from_r_eff,
    write_materials,
    write_movie,
    write_sample,
    write_sample_sheet,
)

__all__ = [
    "BATCHES",
    "FPS",
    "GELS",
    "RATES_UL_MIN",
    "TABLE3_PC_KPA",
    "TABLE4",
    "VE_ROUGHNESS_RMS",
    "SampleTruth",
    "SceneVariant",
    "aspect_ratio",
    "demo_sample_table",
    "ellipse_at",
    "frame_truth_table",
    "gvg_min_time_ms",
    "iter_sample_frames",
    "r_eff_mm",
    "sample_record",
    "sample_truth",
    "semi_axes_from_r_eff",
    "write_materials",
    "write_movie",
    "write_sample",
    "write_sample_sheet",
]
