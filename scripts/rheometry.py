"""Cavitation rheometry of one sample: E_nic from Pc, eta (and mu) from the pressure balance."""

import pandas as pd

from cavrheo.io import open_log, read_json, write_csv, write_json
from cavrheo.rheometry import analyse_sample
from cavrheo.units import mm_to_m, um_to_m

log = open_log(snakemake.log[0], "rheometry")
inp, p = snakemake.input, snakemake.params
fitted = read_json(inp.fitted).get(p.gel_name) if inp.get("fitted") else None
try:
    record, balance, sphericity = analyse_sample(
        pressure_table=pd.read_csv(inp.pressure),
        pressure_meta=read_json(inp.pressure_meta),
        kinetics=read_json(inp.kinetics),
        align=read_json(inp.align),
        frames=pd.read_csv(inp.frames),
        mechanics_table=pd.read_csv(inp.mechanics),
        gel=p.gel,
        needle_radius_m=um_to_m(p.needle_radius_um),
        outer_radius_m=mm_to_m(p.outer_radius_mm),
        options=p.options,
        fitted=fitted,
    )
except Exception as err:  # a numerical failure flags this sample, never the batch
    log.exception("rheometry failed")
    record = {"rheometry_status": "flagged", "rheometry_reason": f"rheometry failed: {err}"}
    balance = sphericity = pd.DataFrame()
write_csv(snakemake.output.balance, balance)
write_csv(snakemake.output.sphericity, sphericity)
write_json(snakemake.output.meta, record)
log.info("%s: %s %s", snakemake.wildcards.sample, record["rheometry_status"],
         record["rheometry_reason"])  # fmt: skip
