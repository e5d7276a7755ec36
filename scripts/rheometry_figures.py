"""Across-sample rheometry figures: E_nic and eta vs rate, balance closure, sphericity."""

import pandas as pd

from cavrheo import plots
from cavrheo.io import manifest_paths, open_log, save_figure

log = open_log(snakemake.log[0], "rheometry_figures")
ids, p, out = snakemake.params.sample_ids, snakemake.params, snakemake.output
samples = pd.read_csv(snakemake.input.samples)


def read(path):
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:  # a sample without a balance fit writes no rows
        return pd.DataFrame()


jobs = dict(zip(ids, map(manifest_paths, snakemake.input.summary), strict=True))  # their files
balances = {s: read(files["balance"]) for s, files in jobs.items()}
spheres = {s: read(files["sphericity"]) for s, files in jobs.items()}
references = {gel: dict(ref) for gel, ref in p.references.items()}
if "e_compression_kpa" in samples:  # the compression E the samples used (config or fit)
    for gel, value in samples.groupby("gel")["e_compression_kpa"].median().items():
        references.setdefault(gel, {})["e_kpa"] = value
save_figure(plots.rheometry_vs_rate(samples, references), out.rate)
save_figure(plots.balance_closure(samples, balances), out.closure)
save_figure(plots.sphere_vs_axisym(samples, spheres, ar_threshold=p.ar_threshold), out.sphericity)
log.info("rheometry figures for %d samples", len(samples))
