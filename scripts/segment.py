"""Segment one movie: per-frame outline measures, onset, collapse and QC images."""

from pathlib import Path

import pandas as pd

from cavrheo.contract import FRAME_COLUMNS
from cavrheo.io import open_log, write_csv, write_json, write_png
from cavrheo.segment import draw_qc, segment_movie
from cavrheo.video import MovieError, iter_frames, probe

log = open_log(snakemake.log[0], "segment")
movie = snakemake.input.movie
fps = snakemake.params.fps
um_per_px = snakemake.params.um_per_px
n_qc = snakemake.params.options.get("n_qc_frames", 4)
qc_dir = Path(snakemake.output.qc)
qc_dir.mkdir(parents=True, exist_ok=True)

meta = {"movie": movie, "fps": fps, "um_per_px": um_per_px, "status": "ok", "reason": ""}

try:
    info = probe(movie, fps=fps)
    meta.update(
        width_px=info.width,
        height_px=info.height,
        n_frames_reported=info.n_frames_reported,
        fps_container=info.fps_container,
        codec=info.codec,
        rotation_deg=info.rotation_deg,
    )
    # A decode failure mid-movie ends segment_movie with ok=False and a reason naming the
    # file and the frames decoded; the rows read before it are kept.
    result = segment_movie(iter_frames(movie), fps=fps, um_per_px=um_per_px, n_qc_frames=n_qc)
except (MovieError, OSError, ValueError) as err:
    log.error("cannot read %s: %s", movie, err)
    write_csv(snakemake.output.frames, pd.DataFrame(columns=list(FRAME_COLUMNS)))
    reason = str(err) if movie in str(err) else f"movie {movie}: {err}"
    meta.update(status="failed", reason=reason, n_frames=0)
    write_json(snakemake.output.meta, meta)
else:
    meta.update(
        n_frames=result.n_frames,
        onset_frame=result.onset_frame,
        collapse_frame=result.collapse_frame,
        segment_reason=result.reason,
    )
    if not result.ok:
        reason = result.reason if movie in result.reason else f"movie {movie}: {result.reason}"
        meta.update(status="failed", reason=reason)
    elif result.reason:
        meta.update(status="flagged", reason=f"movie {movie}: {result.reason}")
    write_csv(snakemake.output.frames, result.frames)
    for qc in result.qc:
        drawn = draw_qc(
            qc.image,
            qc.row,
            needle_mask=qc.needle_mask,
            um_per_px=um_per_px,
            points_xy=qc.points_xy,
        )
        write_png(qc_dir / f"frame_{qc.frame_index:05d}.png", drawn[:, :, ::-1])
    write_json(snakemake.output.meta, meta)
log.info("%s: status %s %s", movie, meta["status"], meta["reason"])
