"""Per-sample scalars that depend on the gel constants (Gc, lengths, De, R_min)."""

from cavrheo.io import open_log, read_json, write_json
from cavrheo.summary import sample_summary

log = open_log(snakemake.log[0], "summary")
record = sample_summary(
    snakemake.params.row,
    snakemake.params.gel,
    needle_radius_um=snakemake.params.needle["inner_radius_um"],
    p_g0_kpa=snakemake.params.rayleigh_plesset["p_g0_kpa"],
    movie=read_json(snakemake.input.frames_meta),
    pressure=read_json(snakemake.input.pressure_meta),
    align=read_json(snakemake.input.align),
    kinetics=read_json(snakemake.input.kinetics),
)
write_json(snakemake.output[0], record)
log.info("%s: %s %s", record["sample"], record["status"], record["reason"])
