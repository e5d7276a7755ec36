"""Segment one movie: per-frame outline measures, outlines, onset, collapse and QC images."""

from pathlib import Path

import pandas as pd

from cavrheo.contract import FRAME_COLUMNS
from cavrheo.io import open_log, write_csv, write_json, write_png
from cavrheo.segment import draw_qc, segment_movie, write_outlines
from cavrheo.video import MovieError, iter_frames, probe

log = open_log(snakemake.log[0], "segment")
movie, fps, um_per_px = snakemake.input.movie, snakemake.params.fps, snakemake.params.um_per_px
overrides = dict(snakemake.params.overrides)
qc_dir = Path(snakemake.output.qc)
qc_dir.mkdir(parents=True, exist_ok=True)
meta = {"movie": movie, "fps": fps, "um_per_px": um_per_px, "status": "ok", "reason": ""}
meta["overrides"] = overrides
result = None
try:
    info = probe(movie, fps=fps)
    meta.update(width_px=info.width, height_px=info.height, codec=info.codec,
                n_frames_reported=info.n_frames_reported, fps_container=info.fps_container,
                rotation_deg=info.rotation_deg)  # fmt: skip
    # A decode failure mid-movie ends segment_movie with ok=False and a reason naming the
    # file and the frames decoded; the rows read before it are kept.
    # The frames table and outlines are streamed to their files (flat memory).
    result = segment_movie(iter_frames(movie), fps=fps, um_per_px=um_per_px,
                           options=snakemake.params.options, **overrides,
                           frames_csv=snakemake.output.frames,
                           outlines_npz=snakemake.output.outlines)  # fmt: skip
except (MovieError, OSError, ValueError) as err:
    log.error("cannot read %s: %s", movie, err)
    reason = str(err) if movie in str(err) else f"movie {movie}: {err}"
    meta.update(status="failed", reason=reason, n_frames=0)
if result is not None:
    meta.update(n_frames=result.n_frames, onset_frame=result.onset_frame,
                collapse_frame=result.collapse_frame, segment_reason=result.reason)  # fmt: skip
    if not result.ok:
        reason = result.reason if movie in result.reason else f"movie {movie}: {result.reason}"
        meta.update(status="failed", reason=reason)
    elif result.reason:
        meta.update(status="flagged", reason=f"movie {movie}: {result.reason}")
    for qc in result.qc:
        drawn = draw_qc(qc.image, qc.row, needle_mask=qc.needle_mask, um_per_px=um_per_px,
                        points_xy=qc.points_xy)  # fmt: skip
        write_png(qc_dir / f"frame_{qc.frame_index:05d}.png", drawn[:, :, ::-1])
if result is None:
    write_csv(snakemake.output.frames, pd.DataFrame(columns=list(FRAME_COLUMNS)))
    write_outlines(snakemake.output.outlines, [])
write_json(snakemake.output.meta, meta)
log.info("%s: status %s %s", movie, meta["status"], meta["reason"])
