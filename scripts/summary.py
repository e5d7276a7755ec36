"""The end of one sample's chain, one cavrheo call a stage: its scalars that depend on
the gel constants (Gc, lengths, De, R_min), then its cavitation rheometry (E_nic from
Pc; eta and mu from the pressure balance)."""

import pandas as pd

from cavrheo.io import open_log, read_json, timed_stage, write_csv, write_json
from cavrheo.rheometry import analyse_sample
from cavrheo.summary import sample_summary
from cavrheo.units import mm_to_m, um_to_m

inp, out, p = snakemake.input, snakemake.output, snakemake.params
row, gel = p.sample["row"], p.sample["gel"]
side = {k: read_json(inp[k]) for k in ("frames_meta", "pressure_meta", "align", "kinetics")}
log = open_log(snakemake.log[0], "summary")
with timed_stage(log, "summary"):
    record = sample_summary(row, gel, needle_radius_um=p.needle["inner_radius_um"],
                            p_g0_kpa=p.rayleigh_plesset["p_g0_kpa"], movie=side["frames_meta"],
                            pressure=side["pressure_meta"], align=side["align"],
                            kinetics=side["kinetics"])  # fmt: skip
    write_json(out.summary, record)
log.info("summary: %s %s %s", record["sample"], record["status"], record["reason"])
fitted = read_json(inp.fitted).get(row["gel"]) if inp.get("fitted") else None
with timed_stage(log, "rheometry"):
    try:
        record, balance, sphericity = analyse_sample(
            pressure_table=pd.read_csv(inp.pressure), pressure_meta=side["pressure_meta"],
            kinetics=side["kinetics"], align=side["align"], frames=pd.read_csv(inp.frames),
            mechanics_table=pd.read_csv(inp.mechanics), gel=gel, fitted=fitted,
            needle_radius_m=um_to_m(p.needle["inner_radius_um"]),
            outer_radius_m=mm_to_m(p.outer_radius_mm), options=p.rheometry,
        )  # fmt: skip
    except Exception as err:  # a numerical failure flags this sample, never the batch
        log.exception("rheometry failed")
        record = {"rheometry_status": "flagged", "rheometry_reason": f"rheometry failed: {err}"}
        balance = sphericity = pd.DataFrame()
    write_csv(out.balance, balance)
    write_csv(out.sphericity, sphericity)
    write_json(out.rheometry, record)
log.info("rheometry: %s %s", record["rheometry_status"], record["rheometry_reason"])
