"""Parse and calibrate one Arduino pressure log and find its events."""

from cavrheo.io import open_log, write_csv, write_json
from cavrheo.pressure import analyse_sample_log

log = open_log(snakemake.log[0], "pressure")
path = snakemake.input.get("log")
table, meta, result = analyse_sample_log(path, calibration=snakemake.params.calibration)
for reason, count in (result.dropped if result else {}).items():
    log.info("%s: dropped %d line(s): %s", path, count, reason)
write_csv(snakemake.output.table, table)
write_json(snakemake.output.meta, meta)
log.info("status %s %s", meta["status"], meta["reason"])
