"""Closed-form checks and convergence studies of the mechanics hierarchy."""

from cavrheo.io import open_log, write_csv
from cavrheo.units import mm_to_m
from cavrheo.verification import verification_table

log = open_log(snakemake.log[0], "verification")
table = verification_table(quick=True, outer_radius_m=mm_to_m(snakemake.params.outer_radius_mm))
write_csv(snakemake.output[0], table)
worst = table["rel_error"].abs().max()
log.info("%d checks, worst relative error %.3g", len(table), worst)
