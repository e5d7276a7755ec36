"""Fit the compression and relaxation curves of materials.tsv (Tables 1 and 2)."""

from pathlib import Path

import pandas as pd

from cavrheo import plots
from cavrheo.io import open_log, save_figure, write_csv, write_json
from cavrheo.materials import fit_materials_table, prony_modulus_kpa
from cavrheo.synth.materials import neo_hookean_engineering_stress_kpa
from cavrheo.validate import read_sheet

log = open_log(snakemake.log[0], "materials")
base = Path(snakemake.params.data_dir)
held = snakemake.params.held_strain
sheet = read_sheet(snakemake.input.sheet)
table1, table2 = fit_materials_table(sheet, base, held_strain=held)
write_csv(snakemake.output.table1, table1)
write_csv(snakemake.output.table2, table2)

fitted = {}
for gel in sheet["gel"].unique():
    c10 = table1.loc[(table1["gel"] == gel) & table1["ok"], "c10_kpa"]
    prony = table2.loc[(table2["gel"] == gel) & table2["ok"]]
    fitted[gel] = {"c10_kpa": c10.mean(), "n_compression": len(c10)}
    if len(prony):
        fitted[gel]["prony"] = {k: prony[k].mean() for k in ("g1", "g2", "tau1_min", "tau2_min")}
write_json(snakemake.output.fitted, fitted)

curves = []
for rec in sheet.itertuples(index=False):
    data = pd.read_csv(base / rec.path)
    key = table1 if rec.test == "compression" else table2
    fit = key[(key["gel"] == rec.gel) & (key["specimen"].astype(str) == str(rec.specimen))]
    if fit.empty or not fit["ok"].iloc[0]:
        continue
    fit = fit.iloc[0]
    if rec.test == "compression":
        x = data["strain"]
        model = neo_hookean_engineering_stress_kpa(x, fit["c10_kpa"])
    else:
        x = data["time_s"]
        model = held * prony_modulus_kpa(
            x,
            fit["e_inf_kpa"],
            fit["e1_kpa"],
            fit["e2_kpa"],
            fit["tau1_min"] * 60,
            fit["tau2_min"] * 60,
        )
    curves.append(
        {
            "gel": rec.gel,
            "specimen": rec.specimen,
            "test": rec.test,
            "x": x,
            "y": data["stress_kpa"],
            "model": model,
        }
    )
save_figure(plots.materials(curves), snakemake.output.figure)
log.info("fitted %d compression and %d relaxation curves", len(table1), len(table2))
