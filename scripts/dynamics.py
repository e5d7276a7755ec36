"""One sample's dynamics, one cavrheo call a stage: the pressure log (calibration, Pc,
collapse), the clock alignment and initiation time, the growth-law fit, AR turn and GVG
minimum, and the wall stresses (RP terms against the chosen mechanics level). Each
stage reads its inputs back from the files the previous ones wrote, as separate jobs did."""

import pandas as pd

from cavrheo.alignment import align_sample, parse_override_s
from cavrheo.io import open_log, read_json, timed_stage, write_csv, write_json, write_manifest
from cavrheo.kinetics import sample_kinetics
from cavrheo.pressure import analyse_sample_log
from cavrheo.sidecar import with_fitted_materials
from cavrheo.wall_stress import sample_wall_stresses

inp, out, p = snakemake.input, snakemake.output, snakemake.params
log = open_log(snakemake.log[0], "dynamics")
frames, movie = pd.read_csv(inp.frames), read_json(inp.frames_meta)
with timed_stage(log, "pressure"):
    table, meta, result = analyse_sample_log(inp.get("log"), calibration=p.calibration)
    for reason, count in (result.dropped if result else {}).items():
        log.info("pressure: %s: dropped %d line(s): %s", inp.get("log"), count, reason)
    write_csv(out.pressure, table)
    write_json(out.pressure_meta, meta)
log.info("pressure: status %s %s", meta["status"], meta["reason"])
with timed_stage(log, "align"):
    override_s = parse_override_s(p.sample["override_s"])
    meta = align_sample(movie, read_json(out.pressure_meta), frames.copy(), override_s=override_s)
    write_json(out.align, meta)
log.info("align: offset %s s, t_init %s s (%s)", meta["offset_s"], meta["t_init_s"], meta["reason"])
with timed_stage(log, "kinetics"):
    meta = sample_kinetics(frames.copy(), movie, p.kinetics)
    write_json(out.kinetics, meta)
log.info("kinetics: status %s %s", meta["status"], meta["reason"])
with timed_stage(log, "mechanics"):
    material = dict(p.sample["material"])
    if inp.get("fitted"):
        material = with_fitted_materials(material, read_json(inp.fitted), p.sample["gel"])
        log.info("mechanics: using fitted materials: %s", material)
    table, meta = sample_wall_stresses(read_json(out.kinetics), read_json(out.align), frames.copy(),
                                       pd.read_csv(out.pressure), material=material,
                                       options=p.mechanics, rayleigh_plesset=p.rayleigh_plesset,
                                       logger=log)  # fmt: skip
    write_csv(out.mechanics, table)
    write_json(out.mechanics_meta, meta)
log.info("mechanics: model %s (%s); level error estimates: %s", meta["model"],
         meta.get("model_reason", ""), meta.get("level_error_estimates"))  # fmt: skip
log.info("mechanics: status %s %s", meta["status"], meta["reason"])
write_manifest(out.manifest, {name: path for name, path in out.items() if name != "manifest"})
