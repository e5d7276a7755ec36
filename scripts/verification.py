"""Closed-form checks and convergence studies of the mechanics hierarchy and of the
cavitation rheometry (criterion limits, finite size, balance recovery)."""

import pandas as pd

from cavrheo.io import open_log, write_csv
from cavrheo.rheometry import verification_rows
from cavrheo.units import mm_to_m
from cavrheo.verification import verification_table

log = open_log(snakemake.log[0], "verification")
table = verification_table(quick=True, outer_radius_m=mm_to_m(snakemake.params.outer_radius_mm))
table = pd.concat([table, verification_rows(quick=True)], ignore_index=True)
write_csv(snakemake.output[0], table)
worst = table["rel_error"].abs().max()
log.info("%d checks, worst relative error %.3g", len(table), worst)
