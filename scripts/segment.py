"""Segment one movie: per-frame outline measures, outlines, onset, collapse and QC images."""

from cavrheo.io import open_log, timed_stage, write_json, write_manifest
from cavrheo.segment import segment_sample

log = open_log(snakemake.log[0], "segment")
out, p = snakemake.output, snakemake.params
with timed_stage(log, "segment"):
    meta = segment_sample(
        snakemake.input.movie,
        fps=p.sample["fps"],
        um_per_px=p.sample["um_per_px"],
        options=p.options,
        overrides=dict(p.sample["overrides"]),
        frames_csv=out.frames,
        outlines_npz=out.outlines,
        qc_dir=out.qc,
        log=log,
    )
    write_json(out.meta, meta)
write_manifest(out.manifest, {"frames": out.frames, "meta": out.meta, "outlines": out.outlines})
log.info("%s: status %s %s", meta["movie"], meta["status"], meta["reason"])
