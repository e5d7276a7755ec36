"""The growth window of a movie: from the first detected frame to the last growing one.

The segmenter reports the onset (first frame with the bubble, growth time zero) and the
first frame in which the bubble is gone. Between the last growing frame and that one the
bubble may be caught collapsing (a shrunken or broken outline): those frames belong to
neither the growth law nor the pressure rise. The collapse itself happened after the
last growing frame and before the first frame that shows the bubble shrunken or gone;
its movie time is taken as the midpoint, with a uniform uncertainty of one frame.
"""

from __future__ import annotations

import math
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


def frame_time_s(frames, frame, fps: float) -> float:
    """Movie time (s) of frame ``frame``: its ``time_s`` in the frames table (the capture
    clock, which counts dropped frames: :func:`cavrheo.video.capture_slots`), else
    ``frame / fps`` (a table without that row); NaN for no frame."""
    if frame is None or not np.isfinite(frame):
        return math.nan
    if "time_s" not in frames:
        return float(frame) / fps
    at = frames.loc[frames["frame"] == frame, "time_s"].to_numpy(float)
    return float(at[0]) if at.size and np.isfinite(at[0]) else float(frame) / fps


def collapse_time_s(frames, span: GrowthWindow, fps: float) -> tuple[float, float]:
    """The collapse's movie time (s) and the width of the interval it lies in (s): the
    midpoint between the last growing frame and the next frame read (a dropped frame
    widens the interval), or half a frame after the last one at the movie's end; NaN, NaN
    when not seen."""
    if not np.isfinite(span.collapse_time_frames):
        return math.nan, math.nan
    t_last = frame_time_s(frames, span.last_frame, fps)
    has_next = bool((frames["frame"] == span.last_frame + 1).any())
    t_next = frame_time_s(frames, span.last_frame + 1, fps) if has_next else t_last + 1.0 / fps
    if t_last == span.last_frame / fps and t_next == (span.last_frame + 1) / fps:
        return span.collapse_time_frames / fps, 1.0 / fps  # no frame dropped there
    return 0.5 * (t_last + t_next), t_next - t_last


def sample_growth_window(frames, movie: dict) -> GrowthWindow:
    """:func:`growth_window` of a frames table and its segmentation record (JSON side file)."""
    return growth_window(
        frames["frame"],
        frames["r_eff_mm"],
        frames["detected"],
        onset_frame=movie.get("onset_frame"),
        collapse_frame=movie.get("collapse_frame"),
    )


# Shapes of the shrink after the collapse instant: R = R_c f(a / w), a the time since
# the instant, w a width (frames). ("q", q): ``(1 - q x)^(1/q)``, q = 1 linear, 0
# exponential, > 1 accelerating, < 0 slower than exponential; all start at a finite
# speed. ("p", p): ``1 - x^p``, a shrink that starts from rest (p = 2: uniform
# deceleration of the wall run backwards, close to a cosine). Priors: uniform over the
# shapes and on log w over SHRINK_WIDTH_FRAMES.
SHRINK_SHAPES = tuple(("q", q) for q in (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0)) + (
    ("p", 1.5),
    ("p", 2.0),
    ("p", 3.0),
)
SHRINK_WIDTH_FRAMES = (1e-2, 1e2)


@dataclass(frozen=True)
class CollapseInstant:
    """When the bubble started to collapse, on the movie clock, within its frame gap.

    Attributes
    ----------
    t_s, se_s : float
        Posterior mean and sd of the instant (s).
    t_mid_s : float
        The frame-gap midpoint (the prior's mean), s.
    n_frames : int
        Shrinking frames used (0: the frame prior alone).
    method : str
        ``shrink`` (the shrinking frames moved the prior: posterior sd below 0.9 of the
        prior's) or ``frame_prior`` (uniform in the gap, sd ``frame_dt / sqrt(12)``).
    """

    t_s: float
    se_s: float
    t_mid_s: float
    n_frames: int
    method: str


def _shrink_shape(x: np.ndarray, shape: tuple[str, float]) -> np.ndarray:
    """``f(x)`` of :data:`SHRINK_SHAPES`: 1 at x = 0, decreasing. ("q", q):
    ``(1 - q x)^(1/q)`` (0 past 1/q) for q > 0, ``exp(-x)`` for q = 0 and
    ``(1 + |q| x)^(-1/|q|)`` for q < 0; ("p", p): ``max(1 - x^p, 0)``."""
    kind, q = shape
    if kind == "p":
        return np.clip(1.0 - x**q, 0.0, None)
    if q > 0:
        return np.clip(1.0 - q * x, 0.0, None) ** (1.0 / q)
    if q == 0:
        return np.exp(-x)
    return (1.0 + (-q) * x) ** (1.0 / q)


def collapse_instant(
    shrink_time_s,
    shrink_r_mm,
    *,
    t_last_s: float,
    frame_dt_s: float,
    peak_radius_mm,
    radius_rel_sd: float,
    exposure_frames: float = 0.5,
    min_frames: int = 3,
    n_phase: int = 100,
    n_width: int = 300,
) -> CollapseInstant:
    """Sub-frame collapse instant from the frames that catch the bubble shrinking.

    The instant lies between the last growth frame ``t_last`` and the next frame (the
    window's bounds, uniform prior: the frame prior of :func:`growth_window`). After it
    the radius follows ``R(t) = R_g(t_c) f_q((t - t_c) / w)``: it starts from the growth
    law's radius at the instant (``peak_radius_mm``, a callable of movie time) and
    shrinks with an unknown shape and width ``w`` (:data:`SHRINK_SHAPES`,
    :data:`SHRINK_WIDTH_FRAMES`), both marginalised (the width by a Laplace step on a
    log grid). Each shrinking frame's radius has the growth frames' relative noise and a
    motion-blur term, the edge's travel during the exposure, uniform:
    ``sd = |dR/dt| exposure / sqrt(12)`` with dR/dt the mean speed since the previous
    frame (``exposure_frames`` x ``frame_dt_s`` the exposure).

    - No shrinking frame (a bubble that vanishes between two frames), or one (a single
      radius fits every instant with some width), leaves the prior: mean at the gap's
      midpoint, sd ``frame_dt / sqrt(12)``.
    - Two frames hardly move it: the shape is unknown, and two radii fit most instants
      with some shape and width (measured with ``min_frames=2``: 1.17 ms rms against
      the prior's 1.17 on a linear two-frame shrink, 1.31 against 1.29 blurred), so
      fewer than ``min_frames`` (3) shrinking frames give the prior without a fit.
      Three or more fix the instant to a fraction of a frame when the shrink is sharp;
      a blurred one widens the posterior towards the prior.

    Parameters
    ----------
    shrink_time_s, shrink_r_mm : array_like
        Movie times (s) and R_eff (mm) of the detected frames after ``t_last_s``, in
        order, up to the first frame without the bubble.
    t_last_s, frame_dt_s : float
        Time of the last growth frame and the frame interval (s).
    peak_radius_mm : callable
        Growth-law radius (mm) at movie times (s), extrapolated past the last frame.
    radius_rel_sd : float
        Relative per-frame radius noise (the growth fit's rms residual over R).
    exposure_frames : float
        Exposure over the frame interval (0.5: 1/480 s at 240 fps).
    min_frames : int
        Fewest shrinking frames fitted; fewer give the frame prior.
    n_phase, n_width : int
        Grid sizes over the instant (within the gap) and over log w.

    Returns
    -------
    CollapseInstant

    Notes
    -----
    Not covered: a shrink so slow that its first frame lies within the window finder's
    3 % drop (that frame counts as growth, so the bounds are a frame late), and a
    segmenter whose blurred edges are biased the same way in every frame (a shared time
    shift, up to half the exposure). ``benchmarks/bench_collapse_instant.py`` measures
    both on shape families the demo does not draw.
    """
    dt = float(frame_dt_s)
    t_mid = float(t_last_s) + 0.5 * dt
    prior_se = dt / math.sqrt(12.0)
    t_k = np.asarray(shrink_time_s, dtype=float)
    r_k = np.asarray(shrink_r_mm, dtype=float)
    good = np.isfinite(t_k) & np.isfinite(r_k) & (r_k > 0) & (t_k > t_last_s)
    t_k, r_k = t_k[good], r_k[good]
    if t_k.size < min_frames or not (dt > 0):
        return CollapseInstant(t_mid, prior_se, t_mid, int(t_k.size), "frame_prior")
    # Phase grid (fractions of the gap) and the anchor radius there.
    phase = (np.arange(n_phase) + 0.5) / n_phase
    t_c = float(t_last_s) + phase * dt
    r_c = np.asarray(peak_radius_mm(t_c), dtype=float)
    r_prev = np.concatenate(([float(peak_radius_mm(float(t_last_s)))], r_k[:-1]))
    speed = np.abs(r_prev - r_k) / np.diff(np.concatenate(([float(t_last_s)], t_k)))
    sd = np.sqrt((radius_rel_sd * r_k) ** 2 + (speed * exposure_frames * dt) ** 2 / 12.0)
    sd = np.maximum(sd, 1e-9)
    log_w = np.linspace(*np.log(np.asarray(SHRINK_WIDTH_FRAMES) * dt), n_width)
    step = float(log_w[1] - log_w[0])
    # ages (phase, 1, point) over widths (1, width, 1)
    age = (t_k[None, :] - t_c[:, None])[:, None, :]
    width = np.exp(log_w)[None, :, None]
    log_post = []
    for shape in SHRINK_SHAPES:
        model = r_c[:, None, None] * _shrink_shape(age / width, shape)
        ll = -0.5 * np.sum(((r_k - model) / sd) ** 2, axis=2)  # (phase, width)
        log_post.append(_laplace_over_grid(ll, step))
    log_post = np.logaddexp.reduce(np.array(log_post), axis=0)
    weight = np.exp(log_post - log_post.max())
    weight /= weight.sum()
    mean = float(np.sum(weight * phase))
    sd_phase = float(np.sqrt(np.sum(weight * (phase - mean) ** 2)))
    # The grid's own spread (one cell) keeps a sharp posterior's sd from reading 0.
    sd_phase = math.hypot(sd_phase, 1.0 / (n_phase * math.sqrt(12.0)))
    se = sd_phase * dt
    method = "shrink" if se < 0.9 * prior_se else "frame_prior"
    return CollapseInstant(float(t_last_s) + mean * dt, se, t_mid, int(t_k.size), method)


def _laplace_over_grid(ll: np.ndarray, step: float) -> np.ndarray:
    """log of the integral over the last axis (a uniform grid of spacing ``step``) of
    ``exp(ll)``: a parabola through the maximum and its neighbours (Laplace), or the
    grid sum where the maximum sits at an end or the peak is wider than the grid."""
    n = ll.shape[-1]
    j = np.clip(np.argmax(ll, axis=-1), 1, n - 2)
    rows = np.arange(ll.shape[0])
    y0, y1, y2 = ll[rows, j - 1], ll[rows, j], ll[rows, j + 1]
    curv = (y0 - 2.0 * y1 + y2) / step**2  # < 0 at a maximum
    shift = np.where(curv < 0, -0.5 * (y2 - y0) / step / np.where(curv < 0, curv, -1.0), 0.0)
    peak = y1 + 0.5 * (y2 - y0) / step * shift + 0.5 * curv * shift**2
    laplace = peak + 0.5 * np.log(2.0 * math.pi / np.maximum(-curv, 1e-300))
    top = ll.max(axis=-1, keepdims=True)
    grid = top[:, 0] + np.log(np.sum(np.exp(ll - top), axis=-1) * step)
    # The Laplace step only where the peak is interior and narrower than ~3 cells.
    sharp = (curv < 0) & (-curv * step**2 > 0.1) & (np.abs(shift) <= step)
    return np.where(sharp, laplace, grid)
