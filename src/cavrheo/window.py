"""The growth window of a movie: from the first detected frame to the last growing one.

The segmenter reports the onset (first frame with the bubble, growth time zero) and the
first frame in which the bubble is gone. Between the last growing frame and that one the
bubble may be caught collapsing (a shrunken or broken outline): those frames belong to
neither the growth law nor the pressure rise. The collapse itself happened after the
last growing frame and before the first frame that shows the bubble shrunken or gone;
its movie time is taken as the midpoint, with a uniform uncertainty of one frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GrowthWindow:
    """Frames of the growth window.

    Attributes
    ----------
    ok, reason : bool, str
    onset_frame, last_frame : int
        First and last frame of growth (inclusive); -1 when not found.
    collapse_time_frames : float
        Collapse time in frame units (``last_frame + 0.5``); NaN when not seen.
    """

    ok: bool
    reason: str
    onset_frame: int = -1
    last_frame: int = -1
    collapse_time_frames: float = float("nan")


def growth_window(
    frame: np.ndarray,
    r_eff_mm: np.ndarray,
    detected: np.ndarray,
    *,
    onset_frame: int | None,
    collapse_frame: int | None,
    drop_fraction: float = 0.03,
) -> GrowthWindow:
    """Find the last growing frame between the onset and the collapse.

    Parameters
    ----------
    frame, r_eff_mm, detected : ndarray
        Per-frame columns of ``results/frames/{sample}.csv``.
    onset_frame, collapse_frame : int or None
        From the segmenter: first frame with the bubble, first frame without it after
        the onset (None: the bubble never vanished within the movie).
    drop_fraction : float
        A frame whose R_eff falls more than this fraction below the running maximum ends
        the growth (the growth law is monotonic; per-frame noise is ~0.3 %, a collapsing
        bubble loses tens of percent in a frame).

    Returns
    -------
    GrowthWindow
    """
    if onset_frame is None:
        return GrowthWindow(False, "no bubble onset")
    frame = np.asarray(frame, dtype=int)
    r = np.asarray(r_eff_mm, dtype=float)
    seen = np.asarray(detected, dtype=float) == 1
    end = int(collapse_frame) if collapse_frame is not None else int(frame.max()) + 1
    pick = (frame >= onset_frame) & (frame < end)
    frames, radii, found = frame[pick], r[pick], seen[pick]
    order = np.argsort(frames)
    frames, radii, found = frames[order], radii[order], found[order]
    last = None
    peak = -np.inf
    for index, radius in zip(frames, radii, strict=True):
        if not np.isfinite(radius):
            continue
        if radius < peak * (1.0 - drop_fraction):
            break
        peak = max(peak, radius)
        last = int(index)
    if last is None or not found.any():
        return GrowthWindow(False, "no detected frame after the onset", onset_frame)
    collapse = last + 0.5 if collapse_frame is not None or last < frames.max() else np.nan
    reason = "" if collapse_frame is not None else "no collapse within the movie"
    return GrowthWindow(True, reason, int(onset_frame), last, float(collapse))


def growth_frames(frames, *, onset_frame: int, last_frame: int):
    """Rows of a frames table that enter the growth fits.

    Parameters
    ----------
    frames : pandas.DataFrame
        ``results/frames/{sample}.csv``.
    onset_frame, last_frame : int
        The growth window (inclusive), from :func:`growth_window`.

    Returns
    -------
    pandas.DataFrame
        Detected frames in the window whose ``quality`` is ``ok`` or ``clipped`` (when
        the column exists) and whose R_eff is measured. ``unsure`` frames are past the
        segmenter's break point and carry no measures; a ``clipped`` frame's area and
        perimeter come from its ellipse, fitted to the unclipped part of the outline.
    """
    pick = (frames["frame"] >= onset_frame) & (frames["frame"] <= last_frame)
    pick &= (frames["detected"] == 1) & frames["r_eff_mm"].notna()
    if "quality" in frames:
        pick &= frames["quality"].isin(["ok", "clipped"])
    return frames[pick]


def smooth_aspect_ratio(time_s, ar, *, window_frames: int = 9, polyorder: int = 2):
    """Aspect ratio smoothed in time for the mechanics (Savitzky-Golay).

    The FE levels take the cavity shape literally, so frame-to-frame measurement noise
    would become a spurious deformation rate. Missing values are interpolated in time.

    Parameters
    ----------
    time_s, ar : array_like
        Times (s) and aspect ratios (>= 1, NaN where not measured).
    window_frames, polyorder : int
        Savitzky-Golay window (odd, shortened to the series) and polynomial order.

    Returns
    -------
    ndarray
        Smoothed AR, clipped to >= 1.
    """
    from scipy.signal import savgol_filter

    t = np.asarray(time_s, dtype=float)
    ar = np.asarray(ar, dtype=float)
    finite = np.isfinite(ar)
    if finite.sum() < 2:
        return np.ones_like(t)
    filled = np.interp(t, t[finite], ar[finite])
    window = min(window_frames, len(t) if len(t) % 2 else len(t) - 1)
    if window > polyorder:
        filled = savgol_filter(filled, window, polyorder)
    return np.maximum(filled, 1.0)


def sample_growth_window(frames, movie: dict) -> GrowthWindow:
    """:func:`growth_window` of a frames table and its segmentation record (JSON side file)."""
    return growth_window(
        frames["frame"],
        frames["r_eff_mm"],
        frames["detected"],
        onset_frame=movie.get("onset_frame"),
        collapse_frame=movie.get("collapse_frame"),
    )
