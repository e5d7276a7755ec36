"""Across-sample figures (Figs. 2-4, 6 in spirit) and the demo's truth comparison."""

from pathlib import Path

import pandas as pd

from cavrheo import plots
from cavrheo.io import open_log, read_json, save_figure

log = open_log(snakemake.log[0], "figures")
ids = snakemake.params.sample_ids
samples = pd.read_csv(snakemake.input.samples)
frames = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.frames, strict=True)}
traces = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.pressure, strict=True)}
offsets = {s: read_json(p).get("offset_s") for s, p in zip(ids, snakemake.input.align, strict=True)}
mechanics = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.mechanics, strict=True)}
out = snakemake.output

save_figure(plots.pressure_traces(samples, traces, offsets), out.pressure)
save_figure(plots.rate_summary(samples), out.rate)
save_figure(plots.shape_vs_time(samples, frames), out.shape)
save_figure(plots.growth_fits(samples), out.growth)
save_figure(plots.ar_vs_deborah(samples), out.deborah)
save_figure(plots.fe_vs_rp(samples, mechanics), out.stresses)

truth = pd.DataFrame()
truth_dir = snakemake.params.truth_dir
if truth_dir:
    records = [read_json(Path(truth_dir) / "samples" / f"{s}.json") for s in ids]
    truth = pd.DataFrame(records)
columns = [
    "pc_kpa",
    "gc_j_m2",
    "t_init_s",
    "r0_mm",
    "r1_mm",
    "tau_ms",
    "t_ar_turn_ms",
    "t_gvg_min_ms",
]
save_figure(plots.recovered_vs_truth(samples, truth, columns), out.truth)
log.info("figures for %d samples", len(samples))
