"""Write one demo sample: movie, Arduino log and ground truth."""

from pathlib import Path

from cavrheo.io import open_log
from cavrheo.synth import write_sample

log = open_log(snakemake.log[0], "demo")
out_dir = Path(snakemake.output.movie).parent.parent
p = snakemake.params
write_sample(
    out_dir,
    p.row,
    seed=p.seed,
    width_px=p.width_px,
    height_px=p.height_px,
    codec=p.codec,
    crf=p.crf,
    ve_roughness_rms=p.ve_roughness_rms,
    pressure_model=p.pressure_model,
)
log.info("wrote demo sample %s into %s", p.row["sample"], out_dir)
