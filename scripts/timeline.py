"""One sample's time axis: the pressure log (calibration, Pc, collapse), the clock
alignment and initiation time, and the growth-law fit, AR turn and GVG minimum."""

import pandas as pd

from cavrheo.alignment import align_sample, parse_override_s
from cavrheo.io import open_log, read_json, write_csv, write_json
from cavrheo.kinetics import sample_kinetics
from cavrheo.pressure import analyse_sample_log

inp, out, p = snakemake.input, snakemake.output, snakemake.params
frames, movie = pd.read_csv(inp.frames), read_json(inp.frames_meta)

log = open_log(snakemake.log.pressure, "pressure")
table, pressure, result = analyse_sample_log(inp.get("log"), calibration=p.calibration)
for reason, count in (result.dropped if result else {}).items():
    log.info("%s: dropped %d line(s): %s", inp.get("log"), count, reason)
write_csv(out.pressure, table)
write_json(out.pressure_meta, pressure)
log.info("status %s %s", pressure["status"], pressure["reason"])
pressure = read_json(out.pressure_meta)  # as the file holds it (NaN as null)

log = open_log(snakemake.log.align, "align")
align = align_sample(movie, pressure, frames.copy(), override_s=parse_override_s(p.override_s))
write_json(out.align, align)
log.info("offset %s s, t_init %s s (%s)", align["offset_s"], align["t_init_s"], align["reason"])

log = open_log(snakemake.log.kinetics, "kinetics")
kinetics = sample_kinetics(frames, movie, p.kinetics)
write_json(out.kinetics, kinetics)
log.info("status %s %s", kinetics["status"], kinetics["reason"])
