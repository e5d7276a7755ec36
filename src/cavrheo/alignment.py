"""The Arduino clock against the movie clock, and the initiation time.

- ``movie_time = pressure_time - offset_s``; the offset matches the collapse seen in
  both signals (:func:`align_clocks`), its se the two sampling intervals' uniform sds
  combined, ``sqrt((dt_p^2 + dt_f^2) / 12)``.
- ``t_init = t_onset - t_start`` on the Arduino clock (:func:`initiation_time_s`), the
  onset from the movie's first detected frame plus the offset when a movie exists,
  else from the pressure kink.
- :func:`align_sample` applies both to one sample's side files (the ``align`` stage).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from cavrheo.io import number
from cavrheo.window import collapse_time_s, frame_time_s, sample_growth_window

__all__ = [
    "ClockAlignment",
    "InitiationTime",
    "align_clocks",
    "align_sample",
    "collapse_offset_se_s",
    "initiation_time_s",
    "parse_override_s",
]


@dataclass(frozen=True)
class ClockAlignment:
    """Offset between the Arduino and movie clocks: ``movie = pressure - offset_s``.

    Attributes
    ----------
    offset_s, offset_se_s : float
        Offset (s) and its standard error.
    method : str
        ``collapse`` (matched collapse times) or ``override`` (given per sample).
    """

    offset_s: float
    offset_se_s: float
    method: str

    def to_movie_s(self, pressure_time_s: float | np.ndarray) -> float | np.ndarray:
        """Movie-clock time of an Arduino-clock time (s)."""
        return pressure_time_s - self.offset_s

    def to_pressure_s(self, movie_time_s: float | np.ndarray) -> float | np.ndarray:
        """Arduino-clock time of a movie-clock time (s)."""
        return movie_time_s + self.offset_s


def align_clocks(
    t_collapse_pressure_s: float,
    t_collapse_movie_s: float,
    *,
    pressure_dt_s: float,
    frame_dt_s: float,
    override_s: float | None = None,
) -> ClockAlignment:
    """Align the Arduino clock to the movie's by the collapse seen in both.

    Parameters
    ----------
    t_collapse_pressure_s : float
        Collapse on the Arduino clock (s), e.g. :attr:`PressureResult.t_collapse_s`.
    t_collapse_movie_s : float
        Collapse on the movie clock (s), from the collapse frame.
    pressure_dt_s, frame_dt_s : float
        Sampling intervals of the log and the movie (s).
    override_s : float, optional
        A per-sample offset (s) to use instead (its se is then 0).

    Returns
    -------
    ClockAlignment
        ``offset_s = t_collapse_pressure_s - t_collapse_movie_s``, so that
        ``movie_time = pressure_time - offset_s``.

    Notes
    -----
    Each collapse time is known to within one sampling interval; taken as uniform there,
    ``offset_se_s = sqrt(pressure_dt^2 / 12 + frame_dt^2 / 12)``.
    """
    if override_s is not None:
        if not math.isfinite(override_s):
            raise ValueError(f"override_s must be finite, got {override_s}")
        return ClockAlignment(float(override_s), 0.0, "override")
    if not (math.isfinite(t_collapse_pressure_s) and math.isfinite(t_collapse_movie_s)):
        raise ValueError(
            f"collapse times must be finite, got {t_collapse_pressure_s} (pressure) and "
            f"{t_collapse_movie_s} (movie)"
        )
    if not (pressure_dt_s > 0 and frame_dt_s > 0):
        raise ValueError(
            f"pressure_dt_s and frame_dt_s must be positive, got {pressure_dt_s}, {frame_dt_s}"
        )
    se = math.sqrt((pressure_dt_s**2 + frame_dt_s**2) / 12.0)
    return ClockAlignment(float(t_collapse_pressure_s - t_collapse_movie_s), se, "collapse")


def collapse_offset_se_s(
    *,
    pressure_collapse_se_s: float,
    stamp_jitter_s: float,
    pressure_dt_s: float,
    frame_dt_s: float,
    movie_se_frames: float = 1.0 / math.sqrt(12.0),
) -> float:
    """Standard error of the collapse alignment's offset from what each side measured, s.

    ``sqrt(se_p^2 + (movie_se_frames frame_dt)^2)``:

    - pressure side ``se_p = sqrt(se_fit^2 + s_t^2 / 2)``: the pressure stage's se of its
      collapse time (``t_collapse_se_s``, from its plateau-and-decay fit, which takes the
      stamps as exact) and the stamp jitter ``s_t`` measured in the same log: the drop
      is located by the two samples that bracket it, each stamped ``s_t`` off. On the
      demo's logs (docs/notes/rheometry.md) this makes the collapse-time z rms 0.6-1.2 at
      200-1000 Hz and 1.3-1.7 at 100 Hz (heavy tails), against 1.5-3.5 for ``se_fit``.
      Without a fitted se, the sampling interval's uniform sd ``pressure_dt / sqrt(12)``.
    - movie side: the collapse falls at an unknown moment between the last growth frame
      and the next, ``frame_dt / sqrt(12)`` (the default ``movie_se_frames``). A rig
      whose movie and log share a trigger, or a scene whose collapse instant is known
      within the frame (the demo draws it mid-gap), may state less.

    The alignment stage's own ``offset_se_s`` (:func:`align_clocks`) is the coarser
    ``sqrt((dt_p^2 + dt_f^2) / 12)`` used for the initiation time.
    """
    fit = pressure_collapse_se_s
    if not (math.isfinite(fit) and fit >= 0):
        fit, stamp_jitter_s = pressure_dt_s / math.sqrt(12.0), 0.0
    jitter = stamp_jitter_s if math.isfinite(stamp_jitter_s) else 0.0
    movie = movie_se_frames * frame_dt_s
    return math.sqrt(fit**2 + 0.5 * jitter**2 + movie**2)


@dataclass(frozen=True)
class InitiationTime:
    """Time from the start of inflation to the cavitation onset (pressure clock).

    Attributes
    ----------
    ok, reason : bool, str
    t_init_s, t_init_se_s : float
        Initiation time (s) and its standard error.
    t_onset_pressure_s : float
        The onset on the Arduino clock (s).
    method : str
        ``movie`` (first detected frame through the alignment), ``pressure_kink`` or
        ``none``.
    """

    ok: bool
    reason: str
    t_init_s: float
    t_init_se_s: float
    t_onset_pressure_s: float
    method: str


def initiation_time_s(
    t_start_s: float,
    *,
    t_start_se_s: float = 0.0,
    t_first_detected_movie_s: float | None = None,
    alignment: ClockAlignment | None = None,
    frame_dt_s: float = 0.0,
    t_onset_kink_s: float | None = None,
    t_onset_kink_se_s: float = 0.0,
    onset_resolved: bool = True,
) -> InitiationTime:
    """``t_init = t_onset - t_start`` on the Arduino clock, the onset from the movie if any.

    Parameters
    ----------
    t_start_s, t_start_se_s : float
        Start of inflation on the Arduino clock (s) and its se.
    t_first_detected_movie_s : float, optional
        Movie time of the first frame with the bubble (s).
    alignment : ClockAlignment, optional
        Required with ``t_first_detected_movie_s``.
    frame_dt_s : float
        Frame interval (s): the first detection lags the onset by up to one frame.
    t_onset_kink_s, t_onset_kink_se_s : float, optional
        Onset from the pressure kink (s) and its se: the fallback without a movie.
    onset_resolved : bool
        Whether that kink was significant; an unresolved kink gives ``ok = False``.

    Returns
    -------
    InitiationTime

    Notes
    -----
    The movie onset is preferred: the collapse is sharp in both signals, so the aligned
    first detection is good to a frame or two, while the pressure kink at the onset is
    faint at low inflation rates. The movie onset is the first detected frame (no
    half-frame correction: the segmenter's convention of growth time zero); its se adds
    the alignment's and a frame's uniform sd.
    """
    if not math.isfinite(t_start_s):
        return InitiationTime(False, "no start of inflation", math.nan, math.nan, math.nan, "none")
    if t_first_detected_movie_s is not None and math.isfinite(t_first_detected_movie_s):
        if alignment is None:
            raise ValueError("t_first_detected_movie_s needs the clock alignment")
        onset = float(alignment.to_pressure_s(t_first_detected_movie_s))
        se = math.sqrt(t_start_se_s**2 + alignment.offset_se_s**2 + frame_dt_s**2 / 12.0)
        return InitiationTime(True, "", onset - t_start_s, se, onset, "movie")
    if t_onset_kink_s is not None and math.isfinite(t_onset_kink_s):
        se = math.hypot(t_start_se_s, t_onset_kink_se_s)
        reason = "" if onset_resolved else "onset kink not resolved in the pressure trace"
        return InitiationTime(
            onset_resolved, reason, t_onset_kink_s - t_start_s, se, t_onset_kink_s, "pressure_kink"
        )
    return InitiationTime(
        False, "no onset (no movie and no pressure kink)", math.nan, math.nan, math.nan, "none"
    )


def parse_override_s(value: Any) -> float | None:
    """A per-sample clock offset from the sample sheet: None when the cell is empty/NaN."""
    if value in ("", None) or value != value:
        return None
    return float(value)


def align_sample(
    movie: Mapping[str, Any],
    pressure: Mapping[str, Any],
    frames: pd.DataFrame,
    *,
    override_s: float | None = None,
) -> dict[str, Any]:
    """The ``align`` record of one sample: clock offset and initiation time.

    Parameters
    ----------
    movie, pressure : mapping
        The segment and pressure side files (``results/frames/{s}.json``,
        ``results/pressure/{s}.json``).
    frames : pandas.DataFrame
        The sample's frame table (contract frame columns).
    override_s : float, optional
        A clock offset given per sample (s), used instead of the collapse match.

    Returns
    -------
    dict
        ``status``, ``reason``, ``offset_s`` (+ ``offset_se_s``, ``method``), ``t_init_s``
        (+ se, the pressure-clock onset and its method), ``t_collapse_movie_s`` and
        ``t_onset_movie_s``. Without both collapses (and no override) the sample is
        flagged (failed when the movie failed) and the offset is NaN; the reason is left
        to the upstream stage that caused it.
    """
    meta = {"status": "ok", "reason": "", "offset_s": math.nan, "t_init_s": math.nan}
    fps = movie["fps"]
    t_collapse_pressure = number(pressure.get("t_collapse_s"))
    span = sample_growth_window(frames, movie)
    # the frames' own clock (time_s: capture slot / fps, dropped frames counted)
    t_collapse_movie, collapse_gap_s = collapse_time_s(frames, span, fps)
    t_onset_movie = frame_time_s(frames, movie.get("onset_frame"), fps)

    if override_s is None and not (
        math.isfinite(t_collapse_pressure) and math.isfinite(t_collapse_movie)
    ):
        missing = (
            "pressure collapse" if not math.isfinite(t_collapse_pressure) else "movie collapse"
        )
        # When the log or the movie is the cause, its own reason already says so.
        upstream = movie["status"] == "failed" or pressure.get("status", "ok") != "ok"
        status = "failed" if movie["status"] == "failed" else "flagged"
        meta.update(status=status, reason="" if upstream else f"clocks not aligned: no {missing}")
    else:
        alignment = align_clocks(
            t_collapse_pressure,
            t_collapse_movie,
            pressure_dt_s=1.0 / number(pressure.get("sample_rate_hz") or math.nan),
            frame_dt_s=collapse_gap_s if math.isfinite(collapse_gap_s) else 1.0 / fps,
            override_s=override_s,
        )
        meta.update(
            offset_s=alignment.offset_s, offset_se_s=alignment.offset_se_s, method=alignment.method
        )
        meta.update(_initiation_record(pressure, alignment, t_onset_movie, fps))
    meta.update(t_collapse_movie_s=t_collapse_movie, t_onset_movie_s=t_onset_movie)
    return meta


def _initiation_record(
    pressure: Mapping[str, Any], alignment: ClockAlignment, t_onset_movie_s: float, fps: float
) -> dict[str, Any]:
    initiation = initiation_time_s(
        number(pressure.get("t_start_s")),
        t_start_se_s=number(pressure.get("t_start_se_s")) or 0.0,
        t_first_detected_movie_s=t_onset_movie_s,
        alignment=alignment,
        frame_dt_s=1.0 / fps,
        t_onset_kink_s=number(pressure.get("t_onset_s")),
        t_onset_kink_se_s=number(pressure.get("t_onset_se_s")) or 0.0,
        onset_resolved=bool(pressure.get("onset_resolved")),
    )
    record = {
        "t_init_s": initiation.t_init_s,
        "t_init_se_s": initiation.t_init_se_s,
        "t_onset_pressure_s": initiation.t_onset_pressure_s,
        "t_init_method": initiation.method,
    }
    if not initiation.ok:
        record.update(status="flagged", reason=f"initiation time: {initiation.reason}")
    return record
