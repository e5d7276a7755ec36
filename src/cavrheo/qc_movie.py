"""QC overlay movie of one sample: the growth window with the outline and the ellipse drawn.

The movie (``results/qc/{sample}.mp4``) lets a person check the segmentation at a glance:

- frames ``onset - margin ... collapse + margin`` of the original movie, streamed through
  :func:`cavrheo.video.iter_frames` (frames before the window are decoded and dropped,
  decoding stops after it; one frame is held at a time);
- the sub-pixel outline of each frame (``results/outlines/{sample}.npz``, when given) as a
  polyline in the colour of the frame's ``quality``, over the fitted ellipse (centroid,
  axes and angle of ``results/frames``) in white with its centre marked;
- a header with the sample, frame index, time (frame / capture fps, ms, and from the
  onset), quality (and the ``measures`` column, which measures stand, when present),
  R_eff and AR, and a legend of the quality colours;
- frames wider than ``max_width_px`` are downscaled (area interpolation); the size is
  made even (yuv420p); H.264 (libx264, ``crf``, preset veryfast) through imageio-ffmpeg's
  ffmpeg, written to a temporary file and moved into place.

A sample whose movie cannot be read, or without any detected frame, still gets a short
movie: a few frames of the movie (or grey frames) with the status and the reason burned
in. Nothing here raises for bad input; :func:`write_qc_movie` returns the status.

Outline file format (written by the segment stage): ``np.savez_compressed`` with
``frame_index`` int64 (n,), ``offsets`` int64 (n+1,), ``x_px`` float32 (M,) and ``y_px``
float32 (M,); frame ``frame_index[k]``'s points are ``x_px[offsets[k]:offsets[k+1]]``, in
full-frame pixels (x = column, y = row, pixel centres at integers).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from cavrheo.units import UM_PER_MM, s_to_ms

__all__ = ["QUALITY_COLOURS", "QCMovieResult", "read_outlines", "write_qc_movie"]

# RGB colours per frame quality; any other quality is drawn magenta with its name.
QUALITY_COLOURS: dict[str, tuple[int, int, int]] = {
    "ok": (0, 210, 0),
    "clipped": (255, 150, 0),
    "unsure": (255, 230, 0),
    "no_bubble": (150, 150, 150),
    "lost": (230, 0, 0),
    "collapsed": (90, 140, 255),
    "rebound": (0, 200, 200),
}
_OTHER = (230, 0, 230)
_HEADER_PX = 34
_LEGEND_PX = 16
_N_STATUS_FRAMES = 24


@dataclass(frozen=True)
class QCMovieResult:
    """What was written: status (``ok``, ``empty`` or ``failed``), reason, frames, size."""

    status: str
    reason: str
    first_frame: int
    n_frames: int
    width_px: int
    height_px: int
    size_bytes: int


def read_outlines(path: str | Path | None) -> dict[int, np.ndarray]:
    """Outline points per frame index, (n, 2) float arrays of (x, y) px; {} when absent."""
    if path is None or not Path(path).is_file():
        return {}
    with np.load(path) as data:
        index = np.asarray(data["frame_index"], dtype=np.int64)
        offsets = np.asarray(data["offsets"], dtype=np.int64)
        x, y = np.asarray(data["x_px"]), np.asarray(data["y_px"])
    if len(offsets) != len(index) + 1 or offsets[-1] != len(x) or len(x) != len(y):
        raise ValueError(f"{path}: offsets do not match frame_index and the points")
    return {
        int(f): np.column_stack([x[offsets[k] : offsets[k + 1]], y[offsets[k] : offsets[k + 1]]])
        for k, f in enumerate(index)
    }


def _window(frames: pd.DataFrame, meta: Mapping[str, Any], margin: int) -> tuple[int, int] | None:
    """First and last frame (inclusive) to show: [onset - margin, collapse + margin]."""
    onset, collapse = meta.get("onset_frame"), meta.get("collapse_frame")
    detected = frames.loc[frames.get("detected", pd.Series(dtype=float)).fillna(0) > 0, "frame"]
    if onset is None or onset != onset:
        if detected.empty:
            return None
        onset = int(detected.min())
    if collapse is None or collapse != collapse:
        collapse = int(detected.max()) + 1 if not detected.empty else int(onset) + 1
    n = int(frames["frame"].max()) + 1 if len(frames) else int(collapse) + margin + 1
    return max(0, int(onset) - margin), min(n - 1, int(collapse) + margin)


def _even(x: float) -> int:
    return max(2, 2 * int(round(x / 2.0)))


def _text(img, text, org, scale, colour=(255, 255, 255)) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def _legend(width: int) -> np.ndarray:
    bar = np.full((_LEGEND_PX, width, 3), 25, np.uint8)
    x = 4
    for name, colour in QUALITY_COLOURS.items():
        if x + 60 > width:
            break
        cv2.rectangle(bar, (x, 4), (x + 9, 12), colour, -1)
        _text(bar, name, (x + 12, 12), 0.33)
        x += 12 + cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, 0.33, 1)[0][0] + 10
    return bar


class _Canvas:
    """Scales a frame, draws the overlays and stacks header, frame and legend (RGB)."""

    def __init__(self, width: int, height: int, max_width_px: int) -> None:
        self.scale = min(1.0, max_width_px / width)
        self.w = _even(width * self.scale)
        self.h = _even(height * self.scale)
        self.sx, self.sy = self.w / width, self.h / height
        self.height = _HEADER_PX + self.h + _LEGEND_PX
        self.legend = _legend(self.w)

    def compose(self, gray: np.ndarray, lines: list[str], colour) -> np.ndarray:
        img = cv2.resize(gray, (self.w, self.h), interpolation=cv2.INTER_AREA)
        out = np.empty((self.height, self.w, 3), np.uint8)
        out[:_HEADER_PX] = 25
        out[_HEADER_PX : _HEADER_PX + self.h] = img[:, :, None]
        out[_HEADER_PX + self.h :] = self.legend
        cv2.rectangle(out, (0, 0), (5, _HEADER_PX - 1), colour, -1)
        for k, line in enumerate(lines[:2]):
            _text(out, line, (9, 13 + 16 * k), 0.4)
        return out

    def draw(self, out: np.ndarray, row: Mapping[str, Any], points, mm_to_px, colour) -> None:
        shift = 4  # cv2 sub-pixel drawing: coordinates times 2**shift
        f = float(1 << shift)
        vals = [_num(row.get(k)) for k in ("centroid_x_mm", "centroid_y_mm", "major_mm")]
        vals += [_num(row.get("minor_mm")), _num(row.get("angle_deg"))]
        if all(math.isfinite(v) for v in vals):
            cx, cy, major, minor, angle = vals
            centre = ((cx * mm_to_px + 0.5) * self.sx - 0.5, (cy * mm_to_px + 0.5) * self.sy - 0.5)
            centre = (centre[0], centre[1] + _HEADER_PX)
            axes = (major / 2 * mm_to_px * self.sx, minor / 2 * mm_to_px * self.sy)
            cv2.ellipse(
                out,
                (int(round(centre[0] * f)), int(round(centre[1] * f))),
                (int(round(axes[0] * f)), int(round(axes[1] * f))),
                angle,
                0,
                360,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
                shift,
            )
            cv2.drawMarker(
                out, (int(round(centre[0])), int(round(centre[1]))), colour, cv2.MARKER_CROSS, 6
            )
        if points is not None and len(points) >= 2:
            pts = np.column_stack(
                [(points[:, 0] + 0.5) * self.sx - 0.5, (points[:, 1] + 0.5) * self.sy - 0.5]
            )
            pts[:, 1] += _HEADER_PX
            poly = np.round(pts * f).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(out, [poly], True, colour, 1, cv2.LINE_AA, shift)


def _num(value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out


def _encode(path: Path, frames: Iterator[np.ndarray], size: tuple[int, int], *, fps, crf) -> int:
    """Encode RGB frames to H.264 atomically; returns the number of frames written."""
    import imageio_ffmpeg

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".mp4", dir=path.parent)
    os.close(fd)
    n = 0
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp,
            size,
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            fps=fps,
            codec="libx264",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-crf", str(int(crf)), "-preset", "veryfast", "-movflags", "+faststart"],
        )
        writer.send(None)
        try:
            for frame in frames:
                writer.send(np.ascontiguousarray(frame))
                n += 1
        finally:
            writer.close()
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return n


def write_qc_movie(
    movie: str | Path,
    frames: pd.DataFrame,
    out_path: str | Path,
    *,
    fps: float,
    um_per_px: float,
    meta: Mapping[str, Any] | None = None,
    outlines: str | Path | Mapping[int, np.ndarray] | None = None,
    sample: str = "",
    margin_frames: int = 6,
    max_width_px: int = 640,
    crf: int = 26,
    movie_fps: float = 24.0,
) -> QCMovieResult:
    """Write the QC overlay movie of one sample (see the module docstring).

    Parameters
    ----------
    movie : path
        The sample's movie (anything :func:`cavrheo.video.iter_frames` reads).
    frames : pandas.DataFrame
        The per-frame table (``results/frames/{sample}.csv``): frame, detected, quality,
        r_eff_mm, ar, centroid_x_mm, centroid_y_mm, major_mm, minor_mm, angle_deg.
    out_path : path
        The .mp4 to write.
    fps, um_per_px : float
        Capture frame rate (time = frame / fps) and image scale.
    meta : mapping, optional
        The segment side JSON: ``onset_frame``, ``collapse_frame``, ``status``, ``reason``.
    outlines : path or mapping, optional
        The outline .npz (or its :func:`read_outlines` mapping).
    margin_frames : int
        Frames shown before the onset and after the collapse.
    max_width_px : int
        Frames wider than this are downscaled.
    crf : int
        libx264 constant rate factor.
    movie_fps : float
        Playback rate of the QC movie.

    Returns
    -------
    QCMovieResult
    """
    # Long only by its signature and docstring (45 lines); the body is 57 lines: read the
    # outlines, probe the movie, stream the overlaid frames into ffmpeg, report.
    from cavrheo.video import MovieError, probe

    meta = dict(meta or {})
    out_path = Path(out_path)
    points, outline_reason = _outline_points(outlines)
    rows = {int(r["frame"]): r for r in frames.to_dict("records")} if len(frames) else {}
    window = _window(frames, meta, int(margin_frames)) if len(frames) else None
    mm_to_px = UM_PER_MM / float(um_per_px)
    try:
        info = probe(movie, fps=fps)
        width, height = info.width, info.height
    except (MovieError, OSError, ValueError) as err:
        return _status_movie(
            out_path, None, f"movie {movie}: {err}", sample, 640, 360, crf, movie_fps, max_width_px
        )
    if window is None:
        why = meta.get("reason") or "no detected frame"
        return _status_movie(
            out_path,
            str(movie),
            f"no growth window: {why}",
            sample,
            width,
            height,
            crf,
            movie_fps,
            max_width_px,
        )
    first = window[0]
    canvas = _Canvas(width, height, max_width_px)
    status = {"reason": outline_reason}
    overlaid = _overlay_frames(
        movie, window, rows, points, canvas, mm_to_px, fps, meta.get("onset_frame"), sample, status
    )
    n = _encode(out_path, overlaid, (canvas.w, canvas.height), fps=movie_fps, crf=crf)
    if n == 0:
        return _status_movie(
            out_path,
            str(movie),
            status["reason"] or "no frame in the window",
            sample,
            width,
            height,
            crf,
            movie_fps,
            max_width_px,
        )
    state = "failed" if meta.get("status") == "failed" else "ok"
    return QCMovieResult(
        state,
        status["reason"] or str(meta.get("reason", "")),
        first,
        n,
        canvas.w,
        canvas.height,
        out_path.stat().st_size,
    )


def _outline_points(
    outlines: str | Path | Mapping[int, np.ndarray] | None,
) -> tuple[Mapping[int, np.ndarray], str]:
    """The outline points by frame, and why none are drawn ("" when they are)."""
    try:
        points = outlines if isinstance(outlines, Mapping) else read_outlines(outlines)
        return points, ""
    except (OSError, KeyError, ValueError) as err:
        return {}, f"outlines not drawn: {err}"


def _overlay_frames(
    movie: str | Path,
    window: tuple[int, int],
    rows: Mapping[int, Mapping[str, Any]],
    points: Mapping[int, np.ndarray],
    canvas: _Canvas,
    mm_to_px: float,
    fps: float,
    onset: Any,
    sample: str,
    status: dict[str, str],
) -> Iterator[np.ndarray]:
    """The window's frames with their overlays; a decode error goes to ``status["reason"]``."""
    from cavrheo.video import MovieError, iter_frames

    first, last = window
    it = iter_frames(movie)
    try:
        for index, gray in enumerate(it):
            if index < first:
                continue
            if index > last:
                break
            row = rows.get(index, {})
            quality = str(row.get("quality", "")) if row else "no row"
            colour = QUALITY_COLOURS.get(quality, _OTHER)
            lines = _overlay_lines(row, quality, index, fps, onset, sample, rows.get(onset))
            out = canvas.compose(gray, lines, colour)
            canvas.draw(out, row, points.get(index), mm_to_px, colour)
            yield out
    except MovieError as err:
        status["reason"] = f"movie {movie}: {err}"
    finally:
        getattr(it, "close", lambda: None)()


def _overlay_lines(
    row: Mapping[str, Any],
    quality: str,
    index: int,
    fps: float,
    onset: Any,
    sample: str,
    onset_row: Mapping[str, Any] | None = None,
) -> list[str]:
    """The two text lines of one frame: sample, frame, time (the table's ``time_s``,
    which counts dropped frames; else frame / fps); quality and measures."""

    def time_s(r, i):
        t = _num((r or {}).get("time_s"))
        return t if np.isfinite(t) else i / fps

    t_s = time_s(row, index)
    t_ms = s_to_ms(t_s)
    since = f" ({s_to_ms(t_s - time_s(onset_row, onset)):+.1f} ms from onset)" if onset else ""
    r_eff, ar = _num(row.get("r_eff_mm")), _num(row.get("ar"))
    stands = row.get("measures")  # which measures stand, when the table says
    measures = f" ({stands})" if isinstance(stands, str) and stands else ""
    return [
        f"{sample}  frame {index}  t = {t_ms:.1f} ms{since}",
        f"quality {quality}{measures}  R_eff {r_eff:.4f} mm  AR {ar:.3f}",
    ]


def _status_movie(
    out_path: Path,
    movie: str | None,
    reason: str,
    sample: str,
    width: int,
    height: int,
    crf: int,
    movie_fps: float,
    max_width_px: int,
) -> QCMovieResult:
    """A short movie that says why there is nothing to show (first frames, or grey)."""
    from cavrheo.video import MovieError, iter_frames

    canvas = _Canvas(width, height, max_width_px)
    state = "failed" if movie is None else "empty"

    def generate() -> Iterator[np.ndarray]:
        grey = np.full((height, width), 60, np.uint8)
        got = 0
        if movie is not None:
            it = iter_frames(movie)
            try:
                for gray in it:
                    yield _labelled(canvas, gray, sample, got, reason, state)
                    got += 1
                    if got >= _N_STATUS_FRAMES:
                        break
            except MovieError:
                pass
            finally:
                getattr(it, "close", lambda: None)()
        for k in range(got, _N_STATUS_FRAMES):
            yield _labelled(canvas, grey, sample, k, reason, state)

    n = _encode(out_path, generate(), (canvas.w, canvas.height), fps=movie_fps, crf=crf)
    return QCMovieResult(state, reason, 0, n, canvas.w, canvas.height, out_path.stat().st_size)


def _labelled(canvas: _Canvas, gray, sample, index, reason, state) -> np.ndarray:
    colour = QUALITY_COLOURS["lost"] if state == "failed" else QUALITY_COLOURS["no_bubble"]
    lines = [f"{sample}  frame {index}  QC: {state.upper()}", reason[:90]]
    return canvas.compose(gray, lines, colour)
