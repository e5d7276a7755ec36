"""Fit the compression and relaxation curves of materials.tsv (Tables 1 and 2)."""

from cavrheo import plots
from cavrheo.io import open_log, save_figure, write_csv, write_json
from cavrheo.materials import fit_materials_table, fitted_gel_materials, material_curves
from cavrheo.validate import read_sheet

log = open_log(snakemake.log[0], "materials")
base, held = snakemake.params.data_dir, snakemake.params.held_strain
sheet = read_sheet(snakemake.input.sheet)
table1, table2 = fit_materials_table(sheet, base, held_strain=held)
write_csv(snakemake.output.table1, table1)
write_csv(snakemake.output.table2, table2)
write_json(snakemake.output.fitted, fitted_gel_materials(sheet["gel"].unique(), table1, table2))
curves = material_curves(sheet, base, table1, table2, held_strain=held)
save_figure(plots.materials(curves), snakemake.output.figure)
log.info("fitted %d compression and %d relaxation curves", len(table1), len(table2))
