"""Across-sample figures (Figs. 2-4, 6 in spirit) and the demo's truth comparison."""

from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo import plots
from cavrheo.io import figure_bytes, number, open_log, read_json, write_bytes
from cavrheo.sidecar import growth_law
from cavrheo.units import ms_to_s
from cavrheo.window import growth_frames

log = open_log(snakemake.log[0], "figures")
ids = snakemake.params.sample_ids
samples = pd.read_csv(snakemake.input.samples)
frames = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.frames, strict=True)}
traces = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.pressure, strict=True)}
aligns = {s: read_json(p) for s, p in zip(ids, snakemake.input.align, strict=True)}
offsets = {s: a.get("offset_s") for s, a in aligns.items()}
kinetics = {s: read_json(p) for s, p in zip(ids, snakemake.input.kinetics, strict=True)}
mechanics = {s: pd.read_csv(p) for s, p in zip(ids, snakemake.input.mechanics, strict=True)}
models = {
    s: read_json(p).get("model") for s, p in zip(ids, snakemake.input.mechanics_meta, strict=True)
}
out = snakemake.output


def save(path, builder, *args, **kwargs):
    """Draw and save one figure; log what it left out. A figure that cannot be drawn
    becomes a placeholder naming the error, so the other figures are kept; a failed
    write (disk full, quota) is not caught: the job fails and leaves no file."""
    try:
        fig = builder(*args, **kwargs)
        data = figure_bytes(fig)  # matplotlib raises on unplottable data when rendering
    except Exception as err:  # noqa: BLE001 - one figure never stops the others
        log.exception("%s could not be drawn", path)
        fig = plots.placeholder(f"{Path(path).name} could not be drawn: {err}")
        data = figure_bytes(fig)
    plots.close_all()
    write_bytes(path, data)
    for note in fig.omitted:
        log.warning("%s: %s", Path(path).name, note)


def growth_figure(sample):
    """R_eff, fit, residuals and AR of one sample's growth window."""
    kin = kinetics[sample]
    t_ms = r_mm = ar = np.empty(0)
    model_ms = model_mm = None
    if kin.get("last_growth_frame") is not None and kin.get("onset_frame") is not None:
        window = growth_frames(
            frames[sample], onset_frame=kin["onset_frame"], last_frame=kin["last_growth_frame"]
        )
        t_ms = (window["time_s"].to_numpy() - kin["growth_t0_movie_s"]) * 1e3
        r_mm, ar = window["r_eff_mm"].to_numpy(), window["ar"].to_numpy()
        law = growth_law(kin)
        if len(t_ms) and np.isfinite(law.tau_ms):
            model_ms = np.linspace(0, t_ms.max(), 300)
            model_mm = law.radius_mm(ms_to_s(model_ms))
    fit = {k: number(kin.get(k)) for k in ("r0_mm", "r1_mm", "tau_ms")}
    fit.update(r2=number(kin.get("fit_r2")), law=kin.get("growth_law"))
    turn = {"kind": kin.get("ar_turn_kind"), "t_ms": number(kin.get("t_ar_turn_ms"))}
    return plots.growth(
        t_ms, r_mm, ar, fit=fit, model_ms=model_ms, model_mm=model_mm, turn=turn, sample=sample
    )


per_sample = Path(out.per_sample)
per_sample.mkdir(parents=True, exist_ok=True)
for sample in ids:
    save(
        per_sample / f"{sample}_aligned.png",
        plots.aligned,
        traces[sample],
        frames[sample],
        offset_s=number(offsets[sample]),
        sample=sample,
        t_onset_movie_s=number(aligns[sample].get("t_onset_movie_s")),
    )
    save(per_sample / f"{sample}_growth.png", growth_figure, sample)
    model = models[sample] or "none"
    save(
        per_sample / f"{sample}_stresses.png",
        plots.stresses,
        mechanics[sample],
        sample=sample,
        model=model,
    )

save(out.pressure, plots.pressure_traces, samples, traces, offsets)
save(out.rate, plots.rate_summary, samples)
save(out.shape, plots.shape_vs_time, samples, frames)
save(out.growth, plots.growth_fits, samples)
save(out.deborah, plots.ar_vs_deborah, samples)
save(out.stresses, plots.fe_vs_rp, samples, mechanics)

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
save(out.truth, plots.recovered_vs_truth, samples, truth, columns)
log.info("figures for %d samples", len(samples))
