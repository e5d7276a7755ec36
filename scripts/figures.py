"""Across-sample figures (Figs. 2-4, 6 in spirit) and the demo's truth comparison."""

from pathlib import Path

import pandas as pd

from cavrheo import figures
from cavrheo.io import manifest_paths, open_log, read_json, write_bytes

log = open_log(snakemake.log[0], "figures")
ids, inp, out = snakemake.params.sample_ids, snakemake.input, snakemake.output


def each(paths, read):
    return {s: read(p) for s, p in zip(ids, paths, strict=True)}


dynamics = [manifest_paths(path) for path in inp.dynamics]  # each dynamics job's files


def each_of(name, read):
    return each([files[name] for files in dynamics], read)


def save(path, job):
    data, omitted = figures.render(job, Path(path).name, log)
    write_bytes(path, data)
    for note in omitted:
        log.warning("%s: %s", Path(path).name, note)


samples = pd.read_csv(inp.samples)
frames, traces = each(inp.frames, pd.read_csv), each_of("pressure", pd.read_csv)
aligns, kinetics = each_of("align", read_json), each_of("kinetics", read_json)
mechanics, meta = each_of("mechanics", pd.read_csv), each_of("mechanics_meta", read_json)
truth = figures.demo_truth(snakemake.params.truth_dir, ids)
per_sample = Path(out.per_sample)
per_sample.mkdir(parents=True, exist_ok=True)
for s in ids:
    jobs = figures.sample_figures(
        s, trace=traces[s], frames=frames[s], align=aligns[s], kinetics=kinetics[s],
        mechanics=mechanics[s], mechanics_meta=meta[s],
    )  # fmt: skip
    for suffix, job in jobs.items():
        save(per_sample / f"{s}_{suffix}.png", job)
tables = dict(traces=traces, frames=frames, aligns=aligns, mechanics=mechanics, truth=truth)
for name, job in figures.summary_figures(samples, **tables).items():
    save(getattr(out, name), job)
log.info("figures for %d samples", len(samples))
