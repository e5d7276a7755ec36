"""The end of one sample's chain, one cavrheo call a stage: its scalars that depend on
the gel constants (Gc, lengths, De, R_min), then its cavitation rheometry (E_nic from
Pc; eta and mu from the pressure balance)."""

import pandas as pd

from cavrheo import io
from cavrheo.rheometry import analyse_sample
from cavrheo.summary import sample_summary
from cavrheo.units import mm_to_m, um_to_m

inp, out, p = snakemake.input, snakemake.output, snakemake.params
row, gel = p.sample["row"], p.sample["gel"]
dynamics = io.manifest_paths(inp.dynamics)  # the dynamics job's files (cavrheo.io)
side = {k: io.read_json(dynamics[k]) for k in ("pressure_meta", "align", "kinetics")}
segment = io.manifest_paths(inp.segment)
side["frames_meta"] = io.read_json(segment["meta"])
log = io.open_log(snakemake.log[0], "summary")
with io.timed_stage(log, "summary"):
    record = sample_summary(row, gel, needle_radius_um=p.needle["inner_radius_um"],
                            p_g0_kpa=p.rayleigh_plesset["p_g0_kpa"], movie=side["frames_meta"],
                            pressure=side["pressure_meta"], align=side["align"],
                            kinetics=side["kinetics"])  # fmt: skip
    io.write_json(out.summary, record)
log.info("summary: %s %s %s", record["sample"], record["status"], record["reason"])
fitted = io.read_json(inp.fitted).get(row["gel"]) if inp.get("fitted") else None
with io.timed_stage(log, "rheometry"):
    try:
        record, balance, sphericity = analyse_sample(
            pressure_table=pd.read_csv(dynamics["pressure"]), pressure_meta=side["pressure_meta"],
            kinetics=side["kinetics"], align=side["align"], frames=pd.read_csv(segment["frames"]),
            mechanics_table=pd.read_csv(dynamics["mechanics"]), gel=gel, fitted=fitted,
            needle_radius_m=um_to_m(p.needle["inner_radius_um"]),
            outer_radius_m=mm_to_m(p.outer_radius_mm), options=p.rheometry,
        )  # fmt: skip
    except Exception as err:  # a numerical failure flags this sample, never the batch
        log.exception("rheometry failed")
        record = {"rheometry_status": "flagged", "rheometry_reason": f"rheometry failed: {err}"}
        balance = sphericity = pd.DataFrame()
    io.write_csv(out.balance, balance)
    io.write_csv(out.sphericity, sphericity)
    io.write_json(out.rheometry, record)
log.info("rheometry: %s %s", record["rheometry_status"], record["rheometry_reason"])
io.write_manifest(out.manifest, {name: path for name, path in out.items() if name != "manifest"})
