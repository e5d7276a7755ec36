"""Parse and calibrate one Arduino pressure log and find its events."""

import pandas as pd

from cavrheo.contract import PRESSURE_COLUMNS
from cavrheo.io import open_log, write_csv, write_json
from cavrheo.pressure import analyse_log

log = open_log(snakemake.log[0], "pressure")
options = dict(snakemake.params.calibration)
events = {"max_dropped_fraction": options.pop("max_dropped_fraction")}
path = snakemake.input.get("log")
meta = {"log": path, "status": "ok", "reason": ""}
table = pd.DataFrame(columns=list(PRESSURE_COLUMNS))

if not path:
    meta.update(status="flagged", reason="no pressure log")
else:
    try:
        result = analyse_log(path, calibration=options, events=events)
    except (OSError, ValueError) as err:
        meta.update(status="failed", reason=f"pressure log {path}: {err}")
    else:
        table = result.table
        meta.update(
            pc_kpa=result.pc_kpa,
            pc_se_kpa=result.pc_se_kpa,
            t_start_s=result.t_start_s,
            t_start_se_s=result.t_start_se_s,
            t_onset_s=result.t_onset_s,
            t_onset_se_s=result.t_onset_se_s,
            onset_resolved=result.onset_resolved,
            t_collapse_s=result.t_collapse_s,
            t_collapse_se_s=result.t_collapse_se_s,
            noise_sd_kpa=result.noise_sd_kpa,
            flags=list(result.flags),
            n_resets=result.n_resets,
            n_wraps=result.n_wraps,
            baseline_kpa=result.baseline_kpa,
            sample_rate_hz=result.sample_rate_hz,
            n_lines=result.n_lines,
            n_dropped=result.n_dropped,
            dropped=result.dropped,
            saturated=result.saturated,
        )
        # An unresolved onset kink matters only without a movie: the aligned first
        # detected frame gives the onset (align rule), so it alone does not flag.
        serious = [flag for flag in result.flags if "onset kink" not in flag]
        if not result.ok or serious:
            why = result.reason if not result.ok else "; ".join(serious)
            meta.update(status="flagged", reason=f"pressure log {path}: {why}")
        for reason, count in result.dropped.items():
            log.info("%s: dropped %d line(s): %s", path, count, reason)
write_csv(snakemake.output.table, table)
write_json(snakemake.output.meta, meta)
log.info("status %s %s", meta["status"], meta["reason"])
