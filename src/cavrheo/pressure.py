"""Arduino pressure logs: parsing, calibration, events (start, onset, Pc, collapse).

A log is what a serial monitor captured from the rig's Arduino: text lines
``stamp<sep>value`` with the stamp from ``millis()`` (or ``micros()``), mixed with boot
banners, headers and junk. :func:`analyse_log` turns one into a calibrated gauge-pressure
table and the inflation's events. Gc from Pc is :mod:`cavrheo.fracture`; the Arduino
clock against the movie's is :mod:`cavrheo.alignment`.

Conventions
-----------
Parsing (:func:`parse_log`)

- A data line is a non-negative integer stamp, a separator (any run of commas,
  semicolons, tabs or spaces), and one finite number; leading and trailing whitespace
  and ``\\r`` are ignored. Every other line is dropped and counted under a reason:
  ``blank``; ``text`` (has letters and printable ASCII only: banners, headers);
  ``binary`` (control or non-ASCII bytes); ``malformed`` (digits and separators that do
  not form one stamp and one number: half-written lines); ``duplicate`` (an exact repeat
  of the previous data line, only when the stamps step by at least 2 units, since at
  higher rates two true samples can share a stamp and value); ``time_glitch`` (a stamp
  that leaves its neighbours by more than ``max(1 s, 100 typical steps)`` while they
  agree with each other: a line fused with a half-written one); ``value_glitch`` (a
  lone reading that leaves both neighbours, in one direction, by more than 10 x the log's
  sample-to-sample spread while they agree: a line cut inside its value, ``1234,10`` for
  ``1234,102``); ``out_of_range``
  (counts outside ``0 .. 2**adc_bits - 1``, impossible for the ADC).
- Clock: a backward step of more than ``max(0.1 s, 10 typical steps)`` is a wrap of the
  32-bit counter when adding ``2**32`` makes it a forward step of at most
  ``max(1 s, 100 typical steps)``, otherwise a reset of the board. A reset's true
  duration is unknown; the new segment is placed one typical step after the old one,
  the sample is flagged and only the segment holding the peak is searched for events. Smaller backward steps are stamp jitter; the table is
  stably sorted by time. ``time_s = (stamp + 0.5) * unit``: the counters truncate, so a
  sample lies on average half a tick after its stamp.

Calibration (:func:`calibrate`)

- ``value_unit`` ``counts``: ``Vout/Vs = N / 2**adc_bits * adc_ref_v / supply_v``;
  ``volts``: ``Vout/Vs = V / supply_v``; then ``P = (Vout/Vs - band_low) /
  (band_high - band_low) * range_psi`` (Honeywell ASDX transfer function).
  ``kpa`` and ``psi`` values are taken as gauge pressure.
- A reading is saturated when its output fraction of supply lies outside
  ``[band_low - saturation_margin, band_high + saturation_margin]``; the margin (default
  0.01 of supply, ~10 counts) keeps a sensor zero offset of a few counts from counting.
  Saturated readings stay in the table and are counted and flagged; the analysis fails
  when more than a quarter of the Pc fit window is saturated (a clipped peak).
- With ``zero_from_baseline`` the pre-inflation baseline is subtracted (the mean, clipped
  at 5 noise sd around the median, of the samples before the start of inflation, or of
  the first ``baseline_s`` when given): the table and Pc are gauge pressure relative to
  it. A log without a flat start keeps its calibrated zero and is flagged.

Events (:func:`detect_events`)

- Collapse: the drop is where two samples in a row after the (median-filtered) maximum
  fall below ``baseline + drop_level * rise``; the last plateau sample is where the
  final descent into it begins (walking back from the drop while one of the three
  samples before is more than ``max(4 noise sd, 3 % of the rise)`` higher), and, where
  that plateau reaches the maximum, the latest sample within that of it. A log that
  peaks at the onset and falls to a lower growth plateau thus keeps the final drop as
  its collapse and the plateau there as Pc, not the onset's peak. With
  three or more decay samples above the baseline, one model is fitted by robust
  (Huber) least squares to the plateau window and the decay: a line up to the collapse
  time ``t_c``, then ``base + (Pc - base) exp(-(t - t_c) / tau)``; ``t_c`` and Pc come
  out together with their se. With fewer decay samples (low rates, fast drops) ``t_c``
  lies between the last plateau sample and the next, where the exponential through
  two decay samples meets the plateau, or at the midpoint (se: the gap / sqrt(12)).
- Pc: the plateau line through the last ``fit_window_s`` (at least ``min_fit_points``
  samples) before the collapse, evaluated at ``t_c``: the peak just before the drop,
  resolved below one count, not the raw maximum of a noisy series. When a quadratic
  term is 3-sd significant in that window (it reaches back across the onset's kink, as
  with fast ramps) the window is halved (at least 6 samples).
- Start of inflation: a least-squares hinge (flat baseline, then a straight rise) on
  the samples up to ``ramp_level`` (85 %) of the rise, below the onset's kink (at
  95-97 % of Pc in the study's traces), its breakpoint resolved between samples.
- Onset (pressure only): a continuous fit of a line that turns, at the onset, into a
  slower quadratic, on the samples from half the rise to the collapse. It is reported
  with ``onset_resolved = False`` unless the kink beats a plain quadratic by 25 noise
  variances, the slope falls by ``onset_min_slope_drop`` and its se is at most
  ``onset_max_se_s``. The movie's first detected frame, mapped through the clock
  alignment, is the preferred onset (:func:`cavrheo.alignment.initiation_time_s`).
- One inflation per log: the global maximum of the median-filtered series is its peak.
- Standard errors of breakpoints come from the Jacobian of the fitted model
  (``cov = s**2 (J^T J)^-1``) or, when wider, half the width of the RSS profile's
  ``Delta RSS < s**2`` set (weak kinks have flat, skewed profiles). They are
  statistical: the ADC's quantisation adds a bias of up to ~0.03 count (for 0.35 count
  of dither) to a flat baseline, i.e. ``0.0075 kPa / ramp slope`` to the start time.
- Noise sd: from the baseline's first differences (outliers clipped), floored at the
  quantisation step over sqrt(12).

Options
-------
:func:`analyse_log` merges its ``calibration`` and ``events`` mappings (a key may sit in
either) over :data:`CALIBRATION_DEFAULTS` and :data:`EVENTS_DEFAULTS`; unknown keys raise.
The rig's keys, :data:`CONFIG_KEYS` (the sensor, its ADC, the zero and the dropped-line
limit), have no default in code: the ``pressure:`` block of ``config/config.yaml`` is
their one source, and a call without one of them raises naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from io import BytesIO
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter
from scipy.optimize import least_squares

from cavrheo.contract import PRESSURE_COLUMNS
from cavrheo.robust import robust_sd
from cavrheo.stamps import steady_times_s
from cavrheo.units import ms_to_s, psi_to_kpa, us_to_s

__all__ = [
    "CALIBRATION_DEFAULTS",
    "CONFIG_KEYS",
    "EVENTS_DEFAULTS",
    "SENSOR_KEYS",
    "EventTimes",
    "Events",
    "ParsedLog",
    "PressureResult",
    "analyse_log",
    "analyse_sample_log",
    "calibrate",
    "detect_events",
    "parse_log",
]

SENSOR_KEYS = (
    "value_unit",
    "range_psi",
    "supply_v",
    "band_low",
    "band_high",
    "adc_bits",
    "adc_ref_v",
)
"""The sensor's and the ADC's keys, :func:`calibrate`'s required arguments:
``value_unit`` (``counts``, ``volts``, ``kpa`` or ``psi``), ``range_psi`` (sensor full
scale, psi gauge), ``supply_v`` (sensor supply, V), ``band_low``/``band_high`` (output at
zero/full scale, fraction of supply), ``adc_bits``, ``adc_ref_v`` (ADC reference, V)."""

CONFIG_KEYS = (*SENSOR_KEYS, "zero_from_baseline", "max_dropped_fraction")
"""The keys of the config's ``pressure:`` block, all required by :func:`analyse_log` (no
default in code): :data:`SENSOR_KEYS`, ``zero_from_baseline`` (subtract the
pre-inflation baseline) and ``max_dropped_fraction`` (flag the sample when more than this
fraction of lines, banners and blank lines excepted, is dropped)."""

CALIBRATION_DEFAULTS: dict[str, object] = {"saturation_margin": 0.01, "time_unit": "ms"}
"""Calibration keys no config sets: ``saturation_margin`` (fraction of supply tolerated
outside the band), ``time_unit`` (``ms`` for millis, ``us`` for micros)."""

EVENTS_DEFAULTS: dict[str, object] = {
    "baseline_s": None,
    "min_rise_kpa": 2.0,
    "fit_window_s": 0.1,
    "min_fit_points": 14,
    "drop_level": 0.5,
    "onset_min_slope_drop": 0.1,
    "onset_max_se_s": 0.01,
    "ramp_level": 0.85,
    "steady_times": True,
}
"""Event keys: ``baseline_s`` (length of the pre-inflation baseline from the log's first
sample, s; ``None``: everything before the detected start), ``min_rise_kpa`` (smallest
rise above baseline that counts as an inflation), ``fit_window_s`` and ``min_fit_points``
(the Pc fit window), ``drop_level`` (fraction of the rise the collapse must fall below),
``onset_min_slope_drop`` (relative slope decrease at the onset kink for it to count as
resolved), ``onset_max_se_s`` (largest standard error of a resolved kink, s),
``ramp_level`` (fraction of the rise up to which the start-of-inflation hinge is fitted),
``steady_times`` (the collapse fit on the index line of the stamps around it,
:func:`steady_times_s`, instead of the stamps themselves)."""

_UNIT_S = {"ms": ms_to_s(1.0), "us": us_to_s(1.0)}
_WRAP = 2**32
# Residual threshold (noise sd) separating decay samples from the plateau.
_DECAY_SIGMA = 4.0
# Delta chi-square for a significant onset kink (a 5-sigma improvement).
_ONSET_CHI2 = 25.0
_COARSE_CANDIDATES = 2000
_REFINE_STEPS = 40


# --------------------------------------------------------------------------- parsing


@dataclass(frozen=True)
class ParsedLog:
    """Data lines of a serial capture.

    Attributes
    ----------
    time_s : numpy.ndarray
        Sample times on the Arduino clock (s), wraps and resets unrolled, sorted.
    value : numpy.ndarray
        The value column, in the log's own unit.
    n_lines : int
        Lines in the capture.
    dropped : dict
        Reason -> number of dropped lines (see the module docstring).
    n_resets, n_wraps : int
        Board resets and counter wrap-arounds found in the stamps.
    segment : numpy.ndarray
        Per sample, the number of resets before it (0 without resets).
    """

    time_s: np.ndarray
    value: np.ndarray
    n_lines: int
    dropped: dict[str, int]
    n_resets: int = 0
    n_wraps: int = 0
    segment: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_dropped(self) -> int:
        """Total dropped lines."""
        return int(sum(self.dropped.values()))


def _normalise(data: bytes) -> bytes:
    """``\n`` line ends, every separator run as one comma, no separators at line ends."""
    data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    data = data.translate(bytes.maketrans(b";\t ", b",,,"))
    while b",," in data:
        data = data.replace(b",,", b",")
    if not data.endswith(b"\n"):
        data += b"\n"
    # Separator runs at either end of a line are leading or trailing whitespace.
    data = data.replace(b"\n,", b"\n").replace(b",\n", b"\n")
    return data[1:] if data.startswith(b",") else data


def _lut(chars: bytes) -> np.ndarray:
    table = np.zeros(256, dtype=bool)
    table[np.frombuffer(chars, dtype=np.uint8)] = True
    return table


_NUMBER_CHARS = _lut(b"0123456789,.+-eE\n")
_SYMBOL_CHARS = _lut(b".+-eE")


def _classify(line: bytes) -> str:
    if any(c < 32 or c > 126 for c in line):
        return "binary"
    if any(chr(c).isalpha() for c in line):
        return "text"
    return "malformed"


def _add(dropped: dict[str, int], reason: str, count: int) -> None:
    if count:
        dropped[reason] = dropped.get(reason, 0) + int(count)


def parse_log(data: bytes | str, *, time_unit: str = "ms") -> ParsedLog:
    """Parse a serial-monitor capture into stamped values, counting every dropped line.

    Parameters
    ----------
    data : bytes or str
        The capture's contents.
    time_unit : {"ms", "us"}
        Unit of the stamp column (``millis()`` or ``micros()``).

    Returns
    -------
    ParsedLog
        Times (s) and values of the data lines, with the dropped-line counts.

    Notes
    -----
    Vectorised over the whole buffer (byte classes and cumulative sums per line, one
    pandas C-parser pass over the lines that pass); only dropped lines are looked at one
    by one. The line grammar and the clock rules are in the module docstring.
    """
    if time_unit not in _UNIT_S:
        raise ValueError(f"time_unit must be 'ms' or 'us', got {time_unit!r}")
    # surrogatepass: text decoded with surrogateescape (or any lone surrogate) still
    # encodes, as non-ASCII bytes that the parser then counts as binary junk.
    raw = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else bytes(data)
    if not raw:
        return ParsedLog(np.empty(0), np.empty(0), 0, {})
    buf_bytes = _normalise(raw)
    buf = np.frombuffer(buf_bytes, dtype=np.uint8)
    ends = np.flatnonzero(buf == 10)
    starts = np.concatenate(([0], ends[:-1] + 1))
    n_lines = ends.size

    # Per-line counts over [start, next start): the newline itself counts as neither.
    is_comma = buf == 44
    n_commas = np.add.reduceat(is_comma, starts)
    n_bad = np.add.reduceat(~_NUMBER_CHARS[buf], starts)
    candidate = (n_bad == 0) & (n_commas == 1)
    # The stamp must be digits only: no sign, point or exponent before the comma.
    comma_of_line = np.full(n_lines, -1)
    commas = np.flatnonzero(is_comma)
    comma_of_line[np.searchsorted(starts, commas, side="right") - 1] = commas
    symbols = np.flatnonzero(_SYMBOL_CHARS[buf])
    symbol_line = np.searchsorted(starts, symbols, side="right") - 1
    candidate[symbol_line[symbols < comma_of_line[symbol_line]]] = False
    lengths = ends - starts
    blank = lengths == 0
    dropped: dict[str, int] = {}
    _add(dropped, "blank", np.count_nonzero(blank))
    for i in np.flatnonzero(~candidate & ~blank):
        _add(dropped, _classify(buf_bytes[starts[i] : ends[i]]), 1)
    if not candidate.any():
        return ParsedLog(np.empty(0), np.empty(0), n_lines, dropped)

    kept = buf[np.repeat(candidate, lengths + 1)].tobytes()
    # low_memory=False: one type inference over the whole column, not per chunk.
    table = pd.read_csv(
        BytesIO(kept), header=None, names=["stamp", "value"], engine="c", low_memory=False
    )
    # Non-numeric columns only arise from number characters that are not numbers
    # ("1-2", "e", "1.2.3"): those rows become NaN and are dropped as malformed.
    stamp = pd.to_numeric(table["stamp"], errors="coerce").to_numpy(dtype=float)
    value = pd.to_numeric(table["value"], errors="coerce").to_numpy(dtype=float)
    # Digit-only stamps parse as integers; only one beyond int64 could fail here.
    good = np.isfinite(value) & np.isfinite(stamp) & (stamp < 2**62)
    _add(dropped, "malformed", np.count_nonzero(~good))
    stamp = stamp[good].astype(np.int64)
    value = value[good]
    return _unroll_clock(stamp, value, n_lines, dropped, _UNIT_S[time_unit])


def _typical_step(stamp: np.ndarray) -> float:
    steps = np.diff(stamp)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else 1.0


def _unroll_clock(
    stamp: np.ndarray, value: np.ndarray, n_lines: int, dropped: dict[str, int], unit_s: float
) -> ParsedLog:
    typical = _typical_step(stamp)
    if stamp.size > 1 and typical >= 2:
        dup = np.concatenate(([False], (stamp[1:] == stamp[:-1]) & (value[1:] == value[:-1])))
        _add(dropped, "duplicate", np.count_nonzero(dup))
        stamp, value = stamp[~dup], value[~dup]

    big = max(1.0 / unit_s, 100.0 * typical)
    if stamp.size > 2:
        before = np.abs(stamp[1:-1] - stamp[:-2]) > big
        after = np.abs(stamp[2:] - stamp[1:-1]) > big
        bridged = np.abs(stamp[2:] - stamp[:-2]) <= big
        glitch = np.concatenate(([False], before & after & bridged, [False]))
        _add(dropped, "time_glitch", np.count_nonzero(glitch))
        stamp, value = stamp[~glitch], value[~glitch]

    n_resets = n_wraps = 0
    reset_at = np.zeros(stamp.size, dtype=np.int64)
    if stamp.size > 1:
        step = np.diff(stamp)
        back = np.flatnonzero(step < -max(0.1 / unit_s, 10.0 * typical))
        correction = np.zeros(stamp.size, dtype=np.int64)
        for i in back:
            wrapped = step[i] + _WRAP
            if 0 <= wrapped <= big:
                correction[i + 1] = _WRAP
                n_wraps += 1
            else:
                correction[i + 1] = -step[i] + int(round(typical))
                reset_at[i + 1] = 1
                n_resets += 1
        stamp = stamp + np.cumsum(correction)

    order = np.argsort(stamp, kind="stable")
    stamp, value, segment = stamp[order], value[order], np.cumsum(reset_at)[order]
    glitch = _value_glitches(value)
    _add(dropped, "value_glitch", np.count_nonzero(glitch))
    keep = ~glitch
    return ParsedLog(
        # millis()/micros() truncate: a sample lies on average half a tick after its stamp.
        time_s=(stamp[keep] + 0.5) * unit_s,
        value=value[keep],
        n_lines=n_lines,
        dropped=dropped,
        n_resets=n_resets,
        n_wraps=n_wraps,
        segment=segment[keep],
    )


def _value_glitches(value: np.ndarray) -> np.ndarray:
    """Lone readings that leave both neighbours far, in one direction, while they agree.

    A serial line cut inside its value (``1234,10`` for ``1234,102``) parses as a sample.
    Far is more than ``10 x`` the log's own sample-to-sample spread (the robust sd of the
    first differences, at least one quantisation step: the smallest non-zero difference)
    and more than 4x the neighbours' own difference. A pressure line cannot leave a level
    for one sample and come back; a step (onset, collapse) has neighbours that disagree.
    """
    glitch = np.zeros(value.size, dtype=bool)
    if value.size < 3:
        return glitch
    diffs = np.diff(value)
    nonzero = np.abs(diffs[diffs != 0])
    quantum = float(nonzero.min()) if nonzero.size else 0.0
    far = 10.0 * max(robust_sd(diffs), quantum)
    if far <= 0:
        return glitch
    before, after = value[1:-1] - value[:-2], value[1:-1] - value[2:]
    nearest = np.minimum(np.abs(before), np.abs(after))
    glitch[1:-1] = (
        (np.sign(before) == np.sign(after))
        & (nearest > far)
        & (np.abs(value[2:] - value[:-2]) < 0.25 * nearest)
    )
    return glitch


# ----------------------------------------------------------------------- calibration


def _options(
    calibration: Mapping[str, object] | None, events: Mapping[str, object] | None
) -> dict[str, object]:
    """Merge the two option mappings over the defaults, rejecting unknown or missing keys."""
    merged: dict[str, object] = {**CALIBRATION_DEFAULTS, **EVENTS_DEFAULTS}
    for name, given in (("calibration", calibration), ("events", events)):
        for key, value in (given or {}).items():
            if key not in merged and key not in CONFIG_KEYS:
                known = ", ".join(sorted((*merged, *CONFIG_KEYS)))
                raise ValueError(f"unknown {name} key {key!r}; known keys: {known}")
            merged[key] = value
    missing = [key for key in CONFIG_KEYS if key not in merged]
    if missing:
        raise ValueError(
            f"pressure calibration lacks {', '.join(missing)} (the config's pressure: block)"
        )
    return merged


def calibrate(
    value: np.ndarray,
    *,
    value_unit: str,
    range_psi: float,
    supply_v: float,
    band_low: float,
    band_high: float,
    adc_bits: int,
    adc_ref_v: float,
    saturation_margin: float = CALIBRATION_DEFAULTS["saturation_margin"],
) -> tuple[np.ndarray, np.ndarray]:
    """Gauge pressure from the log's value column through the ASDX transfer function.

    Parameters
    ----------
    value : array_like
        Value column in ``value_unit``.
    value_unit : {"counts", "volts", "kpa", "psi"}
        What the column holds.
    range_psi : float
        Sensor full-scale range (psi, gauge).
    supply_v : float
        Sensor supply (V).
    band_low, band_high : float
        Sensor output at zero and full scale as fractions of the supply.
    adc_bits : int
        ADC resolution (bits).
    adc_ref_v : float
        ADC reference (V).
    saturation_margin : float
        Fraction of supply tolerated outside the band before a reading is saturated.

    Returns
    -------
    pressure_kpa : numpy.ndarray
        Gauge pressure (kPa), zero offset not removed.
    saturated : numpy.ndarray of bool
        Readings outside the sensor's band.

    Notes
    -----
    ``P = (Vout/Vs - band_low) / (band_high - band_low) * range_psi``; for the shipped
    config's ASDX 0-30 psi on a 10-bit ADC and counts ``N``:
    ``P[kPa] = (N/1024 - 0.1) * 206.843 / 0.8``.
    """
    if value_unit not in ("counts", "volts", "kpa", "psi"):
        raise ValueError(f"value_unit must be counts, volts, kpa or psi, got {value_unit!r}")
    if not (range_psi > 0 and supply_v > 0 and adc_ref_v > 0 and 0 <= band_low < band_high):
        raise ValueError(
            "need range_psi, supply_v, adc_ref_v > 0 and 0 <= band_low < band_high; got "
            f"{range_psi=}, {supply_v=}, {adc_ref_v=}, {band_low=}, {band_high=}"
        )
    if int(adc_bits) != adc_bits or not 1 <= adc_bits <= 32:
        raise ValueError(f"adc_bits must be an integer in 1..32, got {adc_bits}")
    value = np.asarray(value, dtype=float)
    range_kpa = psi_to_kpa(range_psi)
    span = band_high - band_low
    if value_unit in ("counts", "volts"):
        scale = adc_ref_v / (2**adc_bits * supply_v) if value_unit == "counts" else 1 / supply_v
        fraction = value * scale
        pressure_kpa = (fraction - band_low) / span * range_kpa
    else:
        pressure_kpa = psi_to_kpa(value) if value_unit == "psi" else value.copy()
        fraction = band_low + span * pressure_kpa / range_kpa
    saturated = (fraction < band_low - saturation_margin) | (
        fraction > band_high + saturation_margin
    )
    return pressure_kpa, saturated


def _resolution_kpa(opts: Mapping[str, object]) -> float:
    """One quantisation step in kPa (0 for values logged as floats)."""
    if opts["value_unit"] != "counts":
        return 0.0
    span = float(opts["band_high"]) - float(opts["band_low"])
    step = float(opts["adc_ref_v"]) / (2 ** int(opts["adc_bits"]) * float(opts["supply_v"]))
    return psi_to_kpa(step / span * float(opts["range_psi"]))


# ---------------------------------------------------------------------------- events


@dataclass(frozen=True, kw_only=True)
class EventTimes:
    """Event times of one inflation on the Arduino clock, and the level they sit on.

    Attributes
    ----------
    t_start_s, t_start_se_s : float
        Start of inflation (s).
    t_onset_s, t_onset_se_s : float
        Cavitation onset from the pressure kink alone (s).
    onset_resolved : bool
        Whether the kink is significant (see the module docstring).
    t_collapse_s, t_collapse_se_s : float
        Start of the collapse drop (s).
    t_collapse_times : str
        The times the collapse was fitted on: ``steady`` (the stamps' index line) or
        ``stamps``.
    baseline_kpa : float
        Pre-inflation level (kPa): of the input series in :class:`Events`, the zero
        offset removed in :class:`PressureResult`.
    noise_sd_kpa : float
        Sample noise sd (kPa).
    """

    t_start_s: float = math.nan
    t_start_se_s: float = math.nan
    t_onset_s: float = math.nan
    t_onset_se_s: float = math.nan
    onset_resolved: bool = False
    t_collapse_s: float = math.nan
    t_collapse_se_s: float = math.nan
    t_collapse_times: str = "stamps"
    baseline_kpa: float = math.nan
    noise_sd_kpa: float = math.nan

    def event_times(self) -> dict[str, float | bool]:
        """The :class:`EventTimes` fields of this record, by name."""
        return {f.name: getattr(self, f.name) for f in fields(EventTimes)}


@dataclass(frozen=True)
class Events(EventTimes):
    """Events of one inflation on the Arduino clock (the fields of :class:`EventTimes`).

    Attributes
    ----------
    ok, reason : bool, str
        Whether the collapse, Pc and the start were found; why not.
    baseline_se_kpa : float
        Standard error of ``baseline_kpa`` (kPa).
    peak_kpa, peak_se_kpa : float
        Fitted pressure at the collapse, on the input's zero (kPa).
    note : str
        A limitation of an ok result (no pre-inflation baseline: start and zero unknown).
    """

    ok: bool
    reason: str = ""
    baseline_se_kpa: float = math.nan
    peak_kpa: float = math.nan
    peak_se_kpa: float = math.nan
    note: str = ""


def _robust_line(t: np.ndarray, p: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Huber line fit ``p = a + b (t - t[-1])``; returns coefficients and covariance."""
    x = t - t[-1]
    design = np.column_stack((np.ones_like(x), x))
    weights = np.ones_like(p)
    for _ in range(10):
        sw = np.sqrt(weights)
        coef, *_ = np.linalg.lstsq(design * sw[:, None], p * sw, rcond=None)
        resid = p - design @ coef
        # Huber weights at 1.345 sd: 95 % efficiency on Gaussian noise.
        limit = 1.345 * scale
        new = np.minimum(1.0, limit / np.maximum(np.abs(resid), 1e-300))
        if np.allclose(new, weights):
            break
        weights = new
    dof = max(p.size - 2, 1)
    s2 = max(float(np.sum(weights * resid**2) / dof), scale**2 / 4)
    cov = s2 * np.linalg.pinv(design.T @ (design * weights[:, None]))
    return coef, cov


def _suffix_sums(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Suffix sums ``sum_{i>=m} x^k`` (k = 0..4) and ``sum_{i>=m} p x^k`` (k = 0..2).

    Column ``m`` holds the sums from sample ``m`` on; column ``n`` is zero.
    """
    rows = np.vstack([x**k for k in range(5)] + [p * x**k for k in range(3)])
    sums = np.zeros((rows.shape[0], x.size + 1))
    sums[:, :-1] = np.cumsum(rows[:, ::-1], axis=1)[:, ::-1]
    return sums[:5], sums[5:]


def _breakpoint_scan(
    x: np.ndarray,
    p: np.ndarray,
    sums: tuple[np.ndarray, np.ndarray],
    columns: tuple[int, ...],
    cand: np.ndarray,
    c: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """RSS of least-squares fits with a breakpoint ``c`` for every candidate.

    The regressors are a subset ``columns`` of ``[1, x, h, h**2]``, ``h = max(x - c, 0)``;
    ``cand[j]`` is the first sample index with ``x >= c[j]``. With the suffix sums of
    :func:`_suffix_sums` every candidate costs O(1). Returns RSS and coefficients.
    """
    s = sums[0][:, cand]
    q = sums[1][:, cand]
    c1, c2, c3, c4 = c, c**2, c**3, c**4
    sh1 = s[1] - c1 * s[0]
    sh2 = s[2] - 2 * c1 * s[1] + c2 * s[0]
    sh3 = s[3] - 3 * c1 * s[2] + 3 * c2 * s[1] - c3 * s[0]
    sh4 = s[4] - 4 * c1 * s[3] + 6 * c2 * s[2] - 4 * c3 * s[1] + c4 * s[0]
    sxh = s[2] - c1 * s[1]
    sxh2 = s[3] - 2 * c1 * s[2] + c2 * s[1]
    sph = q[1] - c1 * q[0]
    sph2 = q[2] - 2 * c1 * q[1] + c2 * q[0]
    n = np.full_like(c, x.size, dtype=float)
    sx, sx2 = np.full_like(n, sums[0][1, 0]), np.full_like(n, sums[0][2, 0])
    sp, spx = np.full_like(n, sums[1][0, 0]), np.full_like(n, sums[1][1, 0])
    gram = np.array(
        [
            [n, sx, sh1, sh2],
            [sx, sx2, sxh, sxh2],
            [sh1, sxh, sh2, sh3],
            [sh2, sxh2, sh3, sh4],
        ]
    ).transpose(2, 0, 1)
    rhs = np.array([sp, spx, sph, sph2]).T
    idx = np.array(columns)
    gram = gram[:, idx[:, None], idx[None, :]]
    rhs = rhs[:, idx]
    # A tiny ridge keeps candidates with almost no samples after the break solvable.
    ridge = 1e-12 * np.trace(gram, axis1=1, axis2=2)[:, None, None] * np.eye(idx.size)
    coef = np.linalg.solve(gram + ridge, rhs[..., None])[..., 0]
    rss = float(np.sum(p**2)) - np.sum(coef * rhs, axis=1)
    return rss, coef


def _fit_breakpoint(
    t: np.ndarray, p: np.ndarray, columns: tuple[int, ...], *, min_side: int
) -> tuple[float, float, np.ndarray, float] | None:
    """Least-squares breakpoint of ``p(t)`` with regressors ``columns`` (see the scan).

    Scans sample times (coarse, then every sample near the best), then refines between
    samples. Returns (breakpoint, its se, coefficients, RSS) or None when too short.
    """
    n = t.size
    if n < 2 * min_side + 2:
        return None
    origin, scale = t[0], max(t[-1] - t[0], 1e-12)
    x = (t - origin) / scale
    sums = _suffix_sums(x, p)
    lo, hi = min_side, n - min_side
    coarse = np.unique(np.linspace(lo, hi - 1, min(_COARSE_CANDIDATES, hi - lo)).astype(int))
    rss_coarse, _ = _breakpoint_scan(x, p, sums, columns, coarse, x[coarse])
    best = int(np.argmin(rss_coarse))
    left = coarse[max(best - 1, 0)]
    right = coarse[min(best + 1, coarse.size - 1)]
    fine = np.arange(left, right + 1)
    rss, _ = _breakpoint_scan(x, p, sums, columns, fine, x[fine])
    m = int(fine[np.argmin(rss)])
    # Between samples the suffix set is fixed: scan c in (x[m-1], x[m]] and (x[m], x[m+1]].
    cand_parts, c_parts = [], []
    for k in (m, m + 1):
        if lo <= k < hi:
            c_parts.append(np.linspace(x[k - 1], x[k], _REFINE_STEPS, endpoint=False)[1:])
            c_parts.append(np.array([x[k]]))
            cand_parts.append(np.full(_REFINE_STEPS, k))
    cand = np.concatenate(cand_parts)
    cs = np.concatenate(c_parts)
    rss, coef = _breakpoint_scan(x, p, sums, columns, cand, cs)
    j = int(np.argmin(rss))
    c_best, beta = float(cs[j]), coef[j]

    h = np.clip(x - c_best, 0.0, None)
    basis = [np.ones_like(x), x, h, h**2]
    full = dict(zip(columns, beta, strict=True))
    dh = -(full.get(2, 0.0) + 2.0 * full.get(3, 0.0) * h) * (x > c_best)
    jac = np.column_stack([basis[k] for k in columns] + [dh])
    dof = max(n - len(columns) - 1, 1)
    s2 = float(rss[j]) / dof
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    se_local = math.sqrt(max(cov[-1, -1], 0.0))
    # A weak kink has a flat, skewed RSS profile that the local curvature understates:
    # take the half-width of the profile's Delta RSS < s^2 set when it is larger.
    inside = x[coarse][rss_coarse <= float(rss[j]) + s2]
    se_profile = 0.5 * float(inside.max() - inside.min()) if inside.size else 0.0
    return origin + c_best * scale, max(se_local, se_profile) * scale, beta, float(rss[j])


def _first_drop(p: np.ndarray, i_peak: int, level: float) -> int | None:
    """Index of the first of two samples in a row below ``level`` after the peak.

    Two in a row: one low spike is not a collapse.
    """
    low = p[i_peak:] < level
    below = np.flatnonzero(low & np.append(low[1:], True))
    return i_peak + int(below[0]) if below.size else None


def _check_event_inputs(time_s, pressure_kpa, drop_level, min_fit_points):
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(pressure_kpa, dtype=float)
    if t.shape != p.shape or t.ndim != 1:
        raise ValueError("time_s and pressure_kpa must be 1-D arrays of equal length")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise ValueError("time_s must be sorted")
    if not 0 < drop_level < 1:
        raise ValueError(f"drop_level must lie in (0, 1), got {drop_level}")
    if min_fit_points < 3:
        raise ValueError(f"min_fit_points must be >= 3, got {min_fit_points}")
    return t, p


def _baseline(t, p, t_start, t_start_se, noise, explicit) -> tuple[float, float]:
    """Pre-inflation level (kPa) and its se: the samples of ``explicit`` (the
    ``baseline_s`` window) or those well before the start, clipped at 5 noise sd."""
    if explicit is not None:
        base_mask = explicit
    else:
        base_mask = t < t_start - 3 * t_start_se
        if np.count_nonzero(base_mask) < 5:
            base_mask = t < t_start
    # A clipped mean, not the median: the median of quantised samples snaps to a
    # whole count (up to 0.13 kPa off), the mean of dithered ones does not.
    base_values = p[base_mask]
    centre = float(np.median(base_values))
    kept = base_values[np.abs(base_values - centre) <= 5 * noise + 1e-12]
    return float(np.mean(kept)), noise / math.sqrt(kept.size)


# Long by its 9 method options and their numpydoc; the body is the method's steps, each
# a named helper (drop, noise, collapse and peak, start and zero, onset).
def detect_events(
    time_s: np.ndarray,
    pressure_kpa: np.ndarray,
    *,
    baseline_s: float | None = None,
    min_rise_kpa: float = 2.0,
    fit_window_s: float = 0.1,
    min_fit_points: int = 14,
    drop_level: float = 0.5,
    onset_min_slope_drop: float = 0.1,
    onset_max_se_s: float = 0.01,
    ramp_level: float = 0.85,
    resolution_kpa: float = 0.0,
    steady_times: bool = True,
) -> Events:
    """Start of inflation, onset, collapse and the peak pressure of one inflation.

    Parameters
    ----------
    time_s : array_like
        Sorted sample times (s).
    pressure_kpa : array_like
        Calibrated pressure (kPa), any zero.
    baseline_s : float, optional
        Baseline window from the first sample (s); default: all samples before the start.
    min_rise_kpa : float
        Smallest rise above the baseline that counts as an inflation (kPa).
    fit_window_s, min_fit_points : float, int
        Length of the Pc fit window before the collapse (s) and its fewest samples.
    drop_level : float
        The collapse falls below ``baseline + drop_level * rise``.
    onset_min_slope_drop : float
        Relative slope decrease at the onset for the kink to count as resolved.
    onset_max_se_s : float
        Largest standard error of a resolved onset (s); the default, 10 ms, keeps a
        pressure-only t_init within the 20 ms the study needs at 2 se.
    ramp_level : float
        The start-of-inflation hinge is fitted up to ``baseline + ramp_level * rise``:
        as much of the straight ramp as possible, below the onset's kink.
    resolution_kpa : float
        Quantisation step (kPa), the floor of the noise estimate.
    steady_times : bool
        Fit the collapse on the index line of the stamps around it (:func:`steady_times_s`;
        the stamps where that line is refused): the drop is then placed by the logger's
        steady sampling, not by the two stamps around it (0.5-0.7 ms of jitter each).

    Returns
    -------
    Events
        ``ok = False`` with a reason when no inflation and collapse are found.
    """
    t, p = _check_event_inputs(time_s, pressure_kpa, drop_level, min_fit_points)
    if t.size < 4 * min_fit_points:
        return Events(False, f"too few samples ({t.size})")

    smooth = median_filter(p, size=5, mode="nearest")
    i_peak = int(np.argmax(smooth))
    if baseline_s is not None:
        in_base = t <= t[0] + baseline_s
    else:
        in_base = np.arange(t.size) < max(5, i_peak // 20)
    rough_base = float(np.median(p[in_base]))
    rise = float(smooth[i_peak]) - rough_base
    if rise < min_rise_kpa:
        return Events(False, f"no inflation: rise {rise:.2f} kPa < min_rise_kpa {min_rise_kpa}")
    j_drop = _first_drop(p, i_peak, rough_base + drop_level * rise)
    if j_drop is None:
        return Events(False, "no collapse: the pressure never drops after its maximum")

    diffs = np.diff(p[in_base]) if np.count_nonzero(in_base) > 2 else np.diff(p[:j_drop])
    noise = _noise_sd(diffs, resolution_kpa)

    collapse = _collapse_and_peak(
        t, p, float(smooth[i_peak]), i_peak, j_drop, rough_base, noise, rise, fit_window_s,
        min_fit_points, steady_times,
    )  # fmt: skip
    if collapse is None:
        return Events(False, "no collapse: the log ends at the peak")
    t_collapse, t_collapse_se, peak, peak_se, collapse_times = collapse

    i_half = int(np.flatnonzero(p[: i_peak + 1] >= rough_base + 0.5 * rise)[0])
    i_ramp = int(np.flatnonzero(smooth[: i_peak + 1] >= rough_base + ramp_level * rise)[0])
    explicit = in_base if baseline_s is not None else None
    t_start, t_start_se, baseline, baseline_se, note = _start_and_zero(
        t, p, i_ramp, noise, explicit
    )

    i_end = int(np.searchsorted(t, t_collapse, side="right"))
    t_onset, t_onset_se, resolved = _onset(
        t[i_half:i_end], p[i_half:i_end], noise, onset_min_slope_drop
    )
    return Events(
        ok=True,
        baseline_kpa=baseline,
        baseline_se_kpa=baseline_se,
        noise_sd_kpa=noise,
        t_start_s=t_start,
        t_start_se_s=t_start_se,
        t_onset_s=t_onset,
        t_onset_se_s=t_onset_se,
        onset_resolved=resolved and t_onset_se <= onset_max_se_s,
        t_collapse_s=t_collapse,
        t_collapse_se_s=t_collapse_se,
        t_collapse_times=collapse_times,
        peak_kpa=float(peak),
        peak_se_kpa=peak_se,
        note=note,
    )


def _start_and_zero(
    t: np.ndarray, p: np.ndarray, i_ramp: int, noise: float, explicit: np.ndarray | None
) -> tuple[float, float, float, float, str]:
    """(t_start, se, baseline, se, note): the start of inflation on the samples up to
    ``i_ramp`` and the zero before it (on the ``explicit`` window when given); NaN and a
    note when the log starts in the rise."""
    start = _start_of_inflation(t[: i_ramp + 1], p[: i_ramp + 1])
    if start is None:
        note = "no pre-inflation baseline (the log starts in the rise): no start, no zero"
        return math.nan, math.nan, math.nan, math.nan, note
    t_start, t_start_se = start
    baseline, baseline_se = _baseline(t, p, t_start, t_start_se, noise, explicit)
    return t_start, t_start_se, baseline, baseline_se, ""


def _start_of_inflation(t: np.ndarray, p: np.ndarray) -> tuple[float, float] | None:
    """Hinge fit (flat, then a straight rise) on the ramp's samples: (t_start, se) in s.

    None when there is no flat stretch before the rise: fewer than 5 samples before the
    breakpoint, or a single straight line fitting about as well (the hinge must lower
    the RSS by 25 noise variances, a 5-sd improvement): the log started after the pump.
    """
    hinge = _fit_breakpoint(t, p, (0, 2), min_side=5)
    if hinge is None:
        return None
    t_start, t_start_se, _, rss_hinge = hinge
    if np.count_nonzero(t < t_start) < 5:
        return None
    x = (t - t[0]) / max(t[-1] - t[0], 1e-12)
    line = np.polynomial.polynomial.polyfit(x, p, 1)
    rss_line = float(np.sum((p - np.polynomial.polynomial.polyval(x, line)) ** 2))
    variance = rss_hinge / max(t.size - 3, 1)
    if rss_line - rss_hinge < 25.0 * variance:
        return None
    return t_start, t_start_se


def _noise_sd(diffs: np.ndarray, resolution_kpa: float) -> float:
    """Sample noise sd from first differences of a flat stretch (kPa).

    The sd of the differences over sqrt(2), after clipping outliers beyond 5 robust sd.
    The robust sd (MAD) alone fails on quantised data, where most differences are 0 and
    the MAD with them, so the clip is at least 5 quantisation steps; the result is at
    least the quantisation noise, step / sqrt(12).
    """
    spread = robust_sd(diffs)
    kept = diffs[np.abs(diffs - np.median(diffs)) <= 5 * max(spread, resolution_kpa) + 1e-12]
    noise = float(np.std(kept)) / math.sqrt(2) if kept.size > 1 else 0.0
    return max(noise, resolution_kpa / math.sqrt(12), 1e-9)


def _curved(t: np.ndarray, p: np.ndarray, noise: float) -> bool:
    """Whether a quadratic term is 3-sd significant in ``p(t)`` (noise sd known)."""
    if t.size < 5:
        return False
    x = (t - t.mean()) / max(float(np.ptp(t)), 1e-12)
    design = np.column_stack((np.ones_like(x), x, x**2))
    coef, *_ = np.linalg.lstsq(design, p, rcond=None)
    se = noise * math.sqrt(float(np.linalg.pinv(design.T @ design)[2, 2]))
    return abs(float(coef[2])) > 3.0 * se


def _window_start(t: np.ndarray, i_end: int, window_s: float, min_points: int) -> int:
    """First index of the fit window ending at ``i_end``: ``window_s`` long, >= min_points."""
    i_lo = min(int(np.searchsorted(t, t[i_end] - window_s)), i_end - min_points + 1)
    return max(i_lo, 0)


def _descent_start(p: np.ndarray, i_peak: int, j_drop: int, top: float, threshold: float) -> int:
    """The last plateau sample: where the final descent into ``j_drop`` begins.

    Walking back from the drop, a sample still lies on the descent while one of the
    three samples before it is more than ``threshold`` higher. Where the plateau ends at
    the global maximum (a ramp to the collapse) this is the latest sample within
    ``threshold`` of ``top``, as before; where the pressure peaked earlier and fell to a
    lower plateau (a peak at the onset, then growth against a falling pressure) the
    plateau just before the drop is taken, not the peak at the onset.
    """
    i = j_drop - 1
    while i > i_peak and float(np.max(p[max(i - 3, i_peak) : i])) > p[i] + threshold:
        i -= 1
    if p[i] >= top - threshold:
        # The old rule's answer where the plateau reaches the top: the latest sample
        # within the threshold of it (a single low sample inside the plateau is kept).
        near_top = np.flatnonzero(p[i:j_drop] >= top - threshold)
        i += int(near_top[-1])
    return i


def _collapse_and_peak(
    t: np.ndarray,
    p: np.ndarray,
    top: float,
    i_peak: int,
    j_drop: int,
    base: float,
    noise: float,
    rise: float,
    window_s: float,
    min_points: int,
    steady_times: bool = False,
) -> tuple[float, float, float, float, str] | None:
    """Collapse time and the pressure there, each with its se, and the times fitted on:
    (t_c, se, P_c, se, ``steady`` | ``stamps``).

    The last plateau sample is where the final descent into ``j_drop`` begins
    (:func:`_descent_start`, with ``threshold = max(4 sd, 3 % of the rise)`` against the
    plateau maximum ``top`` of the median-filtered series, so a spike does not set it).
    With three or more decay
    samples clearly above the baseline, one model is fitted (robust least squares) to
    the plateau window and the decay: a line up to ``t_c`` continued by
    ``base + (P_c - base) exp(-(t - t_c) / tau)``. With fewer, a robust line through the
    window is evaluated at ``t_c``, which lies where the exponential through the two
    decay samples meets the plateau, or at the midpoint of the gap.
    """
    threshold = max(_DECAY_SIGMA * noise, 0.03 * rise)
    i_last = _descent_start(p, i_peak, j_drop, top, threshold)
    if i_last + 1 >= t.size:
        return None
    i_lo = _window_start(t, i_last, window_s, min_points)
    if _curved(t[i_lo : i_last + 1], p[i_lo : i_last + 1], noise):
        # The window reaches back across the onset's kink (fast ramps): halve it.
        i_lo = _window_start(t, i_last, window_s / 2, max(6, min_points // 2))
    times, line_se = "stamps", 0.0
    if steady_times:
        stretch = slice(i_lo, min(i_last + 41, t.size))
        steady, steady_se, _ = steady_times_s(t[stretch])
        if math.isfinite(steady_se):
            t = t.copy()
            t[stretch] = steady
            times, line_se = "steady", steady_se
    coef, cov = _robust_line(t[i_lo : i_last + 1], p[i_lo : i_last + 1], noise)
    floor = base + max(5 * noise, 0.05 * rise)
    after = p[i_last + 1 : i_last + 41]
    n_decay = int(np.argmax(after < floor)) if np.any(after < floor) else after.size
    t_a, t_d = t[i_last], t[i_last + 1]
    bracket_se = (t_d - t_a) / math.sqrt(12)

    if n_decay >= 3:
        joint = _joint_collapse_fit(t, p, i_lo, i_last + n_decay, t_a, coef, base, noise)
        if joint is not None:
            tc, tc_se, level, level_se = joint
            return tc, math.hypot(tc_se, line_se), level, level_se, times
    tc, tc_se = t_a + 0.5 * (t_d - t_a), bracket_se
    if n_decay >= 2 and coef[0] > base:
        td, y = t[i_last + 1 : i_last + 3], p[i_last + 1 : i_last + 3] - base
        if y[0] > y[1] > 0:
            rate = math.log(y[0] / y[1]) / (td[1] - td[0])
            tc = float(np.clip(td[0] - math.log((coef[0] - base) / y[0]) / rate, t_a, t_d))
    dx = tc - t_a
    peak_se = math.sqrt(max(cov[0, 0] + 2 * dx * cov[0, 1] + dx**2 * cov[1, 1], 0.0))
    return float(tc), math.hypot(tc_se, line_se), float(coef[0] + coef[1] * dx), peak_se, times


def _joint_collapse_fit(
    t: np.ndarray,
    p: np.ndarray,
    i_lo: int,
    i_hi: int,
    t_a: float,
    line: np.ndarray,
    base: float,
    noise: float,
) -> tuple[float, float, float, float] | None:
    """Fit plateau line + exponential decay on samples ``i_lo..i_hi``; see above."""
    tw, pw = t[i_lo : i_hi + 1] - t_a, p[i_lo : i_hi + 1]

    def model(theta: np.ndarray) -> np.ndarray:
        level, slope, tc, log_tau = theta
        decay = base + (level - base) * np.exp(-np.clip(tw - tc, 0.0, None) / np.exp(log_tau))
        return np.where(tw <= tc, level + slope * (tw - tc), decay)

    y = pw[tw > 0] - base
    tau0 = 0.02
    if y.size >= 2 and y[0] > y[-1] > 0:
        tau0 = float((tw[tw > 0][-1] - tw[tw > 0][0]) / math.log(y[0] / y[-1]))
    # Mean step: the median can be 0 when several samples share a millisecond stamp.
    dt = float((tw[-1] - tw[0]) / (tw.size - 1))
    theta0 = np.array([line[0], line[1], 0.0, math.log(max(tau0, dt))])
    lower = [-np.inf, -np.inf, tw[0], math.log(dt / 10)]
    upper = [np.inf, np.inf, tw[-1], math.log(10.0)]
    fit = least_squares(
        lambda th: (model(th) - pw) / noise,
        theta0,
        bounds=(lower, upper),
        loss="huber",
        f_scale=1.345,
        x_scale=[noise, noise / max(dt, 1e-6), dt, 1.0],
    )
    if not fit.success:
        return None
    dof = max(pw.size - 4, 1)
    s2 = max(2 * fit.cost / dof, 0.25)
    # Residuals are in noise units, so the Jacobian gives the covariance directly.
    cov = s2 * np.linalg.pinv(fit.jac.T @ fit.jac)
    level, _, tc, _ = fit.x
    return (
        float(t_a + tc),
        math.sqrt(max(cov[2, 2], 0.0)),
        float(level),
        math.sqrt(max(cov[0, 0], 0.0)),
    )


def _onset(
    t: np.ndarray, p: np.ndarray, noise: float, min_slope_drop: float
) -> tuple[float, float, bool]:
    """Onset from the kink of a line turning into a slower quadratic; (t, se, resolved)."""
    fit = _fit_breakpoint(t, p, (0, 1, 2, 3), min_side=max(5, t.size // 50))
    if fit is None:
        return math.nan, math.nan, False
    t_onset, se, coef, rss = fit
    # Without a kink the window is one quadratic; the kink must beat it clearly.
    x = (t - t[0]) / max(t[-1] - t[0], 1e-12)
    quad = np.polynomial.polynomial.polyfit(x, p, 2)
    rss_quad = float(np.sum((p - np.polynomial.polynomial.polyval(x, quad)) ** 2))
    slope_before, slope_after = coef[1], coef[1] + coef[2]
    resolved = bool(
        (rss_quad - rss) / noise**2 > _ONSET_CHI2
        and slope_before > 0
        and slope_after < (1 - min_slope_drop) * slope_before
    )
    return t_onset, se, resolved


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class PressureResult(EventTimes):
    """A pressure log analysed: calibrated table, events and parse statistics.

    The event times are the fields of :class:`EventTimes` (``baseline_kpa``: the zero
    offset found on the pre-inflation baseline).

    Attributes
    ----------
    table : pandas.DataFrame
        ``time_s`` (Arduino clock, s) and ``pressure_kpa`` (gauge, baseline removed when
        ``zero_from_baseline``), sorted by time.
    ok, reason : bool, str
        ``ok``: the events and Pc were found. ``reason``: why not, or, when ok, the flags
        joined by ``"; "`` (empty for a clean log).
    flags : tuple of str
        Conditions a person should look at (dropped fraction above threshold, saturated
        readings, clock resets, an unresolved onset kink).
    pc_kpa, pc_se_kpa : float
        Critical pressure (gauge, kPa) and its standard error.
    n_lines, n_dropped : int
        Lines in the log and lines dropped.
    dropped : dict
        Reason -> dropped lines.
    saturated : int
        Readings outside the sensor's band (kept in the table).
    sample_rate_hz : float
        Mean logging rate (Hz).
    n_resets, n_wraps : int
        Clock resets and wrap-arounds.
    """

    table: pd.DataFrame
    ok: bool
    reason: str
    flags: tuple[str, ...] = ()
    pc_kpa: float = math.nan
    pc_se_kpa: float = math.nan
    n_lines: int = 0
    n_dropped: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    saturated: int = 0
    sample_rate_hz: float = math.nan
    n_resets: int = 0
    n_wraps: int = 0

    @property
    def flagged(self) -> bool:
        """Whether any flag was raised."""
        return bool(self.flags)

    def record(self) -> dict[str, object]:
        """The values of the ``pressure`` stage's side file (``results/pressure/{s}.json``)."""
        return {
            "pc_kpa": self.pc_kpa,
            "pc_se_kpa": self.pc_se_kpa,
            "t_start_s": self.t_start_s,
            "t_start_se_s": self.t_start_se_s,
            "t_onset_s": self.t_onset_s,
            "t_onset_se_s": self.t_onset_se_s,
            "onset_resolved": self.onset_resolved,
            "t_collapse_s": self.t_collapse_s,
            "t_collapse_se_s": self.t_collapse_se_s,
            "t_collapse_times": self.t_collapse_times,
            "noise_sd_kpa": self.noise_sd_kpa,
            "flags": list(self.flags),
            "n_resets": self.n_resets,
            "n_wraps": self.n_wraps,
            "baseline_kpa": self.baseline_kpa,
            "sample_rate_hz": self.sample_rate_hz,
            "n_lines": self.n_lines,
            "n_dropped": self.n_dropped,
            "dropped": self.dropped,
            "saturated": self.saturated,
        }


def analyse_log(
    path: str | PathLike[str],
    *,
    calibration: Mapping[str, object],
    events: Mapping[str, object] | None = None,
) -> PressureResult:
    """Parse, calibrate and find the events of one Arduino pressure log.

    Parameters
    ----------
    path : path-like
        The serial capture (text).
    calibration : mapping
        Every key of :data:`CONFIG_KEYS` (the config's ``pressure:`` block), and any of
        :data:`CALIBRATION_DEFAULTS` (missing ones take the defaults).
    events : mapping, optional
        Keys of :data:`EVENTS_DEFAULTS`. The two mappings are merged (a key may sit in
        either), so a config's single ``pressure:`` block can be passed as one of them.

    Returns
    -------
    PressureResult
        Failures (no data, no inflation, no collapse) are ``ok = False`` with a reason
        naming the file; flags do not make the result fail.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ValueError
        On unknown or missing option keys or bad calibration values.
    """
    opts = _options(calibration, events)
    path = Path(path)
    parsed = parse_log(path.read_bytes(), time_unit=str(opts["time_unit"]))
    wrong_unit = _decimals_as_counts(path, parsed, opts)
    if wrong_unit is not None:
        return wrong_unit
    log = _calibrated(parsed, opts)
    flags = _log_flags(parsed, log, float(opts["max_dropped_fraction"]))
    common = log.statistics(parsed)
    if log.time_s.size == 0:
        table = pd.DataFrame({"time_s": log.time_s, "pressure_kpa": log.pressure_kpa})
        return PressureResult(table, False, f"{path.name}: no data lines", tuple(flags), **common)

    found = _events_of_run(parsed, log, opts)
    zeroed = bool(opts["zero_from_baseline"]) and found.ok and math.isfinite(found.baseline_kpa)
    zero = found.baseline_kpa if zeroed else 0.0
    table = pd.DataFrame({"time_s": log.time_s, "pressure_kpa": log.pressure_kpa - zero})
    if not found.ok:
        return PressureResult(table, False, f"{path.name}: {found.reason}", tuple(flags), **common)

    window = (log.time_s >= found.t_collapse_s - float(opts["fit_window_s"])) & (
        log.time_s <= found.t_collapse_s
    )
    # A clipped sensor saturates the whole peak; a lone stuck reading does not count.
    if np.count_nonzero(log.saturated & window) > 0.25 * max(np.count_nonzero(window), 1):
        return PressureResult(
            table, False, f"{path.name}: sensor saturated at the peak", tuple(flags), **common
        )
    if found.note:
        flags.append(found.note)
    if not found.onset_resolved:
        flags.append("onset kink not resolved in the pressure trace")
    pc_se = math.hypot(found.peak_se_kpa, found.baseline_se_kpa if zeroed else 0.0)
    return PressureResult(
        table,
        True,
        "; ".join(flags),
        tuple(flags),
        pc_kpa=found.peak_kpa - zero,
        pc_se_kpa=pc_se,
        **found.event_times(),
        **common,
    )


@dataclass(frozen=True)
class _CalibratedLog:
    """The data lines of a log in kPa, impossible readings dropped."""

    time_s: np.ndarray
    pressure_kpa: np.ndarray
    saturated: np.ndarray
    segment: np.ndarray
    dropped: dict[str, int]

    @property
    def n_dropped(self) -> int:
        return int(sum(self.dropped.values()))

    def statistics(self, parsed: ParsedLog) -> dict[str, object]:
        """The parse statistics of :class:`PressureResult`."""
        t = self.time_s
        sample_rate = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else math.nan
        return dict(
            n_lines=parsed.n_lines,
            n_dropped=self.n_dropped,
            dropped=self.dropped,
            saturated=int(np.count_nonzero(self.saturated)),
            sample_rate_hz=float(sample_rate),
            n_resets=parsed.n_resets,
            n_wraps=parsed.n_wraps,
        )


def _decimals_as_counts(
    path: Path, parsed: ParsedLog, opts: Mapping[str, object]
) -> PressureResult | None:
    """A failed result when most values are decimals but whole ADC counts are configured.

    Volts (or kPa) logged where counts are configured: say so, with the config key to
    change, rather than "no data lines".
    """
    if opts["value_unit"] != "counts":
        return None
    decimal = parsed.value != np.round(parsed.value)
    if not (decimal.size and np.count_nonzero(decimal) > decimal.size / 2):
        return None
    lo, hi = np.nanmin(parsed.value), np.nanmax(parsed.value)
    table = pd.DataFrame({"time_s": np.empty(0), "pressure_kpa": np.empty(0)})
    return PressureResult(
        table,
        False,
        f"{path.name}: values are decimals ({lo:.4g} to {hi:.4g}) but config "
        "pressure.value_unit is counts (whole ADC counts): if the log holds volts, "
        "set pressure.value_unit: volts",
        (),
        n_lines=parsed.n_lines,
        n_dropped=int(np.count_nonzero(decimal)),
        dropped={**parsed.dropped, "out_of_range": int(np.count_nonzero(decimal))},
        saturated=0,
        sample_rate_hz=math.nan,
        n_resets=parsed.n_resets,
        n_wraps=parsed.n_wraps,
    )


def _calibrated(parsed: ParsedLog, opts: Mapping[str, object]) -> _CalibratedLog:
    """Calibrate the parsed values; counts outside the ADC's range are dropped lines."""
    pressure, saturated = calibrate(
        parsed.value,
        **{k: opts[k] for k in (*SENSOR_KEYS, "saturation_margin")},
    )
    dropped = dict(parsed.dropped)
    time_s, segment = parsed.time_s, parsed.segment
    if opts["value_unit"] == "counts":
        impossible = (parsed.value < 0) | (parsed.value >= 2 ** int(opts["adc_bits"]))
        impossible |= parsed.value != np.round(parsed.value)
        _add(dropped, "out_of_range", np.count_nonzero(impossible))
        keep = ~impossible
        time_s, pressure, saturated, segment = (
            time_s[keep], pressure[keep], saturated[keep], segment[keep],
        )  # fmt: skip
    return _CalibratedLog(time_s, pressure, saturated, segment, dropped)


def _log_flags(parsed: ParsedLog, log: _CalibratedLog, limit: float) -> list[str]:
    """Flags of the log itself: junk lines above ``limit``, saturation, clock resets."""
    flags = []
    junk = log.n_dropped - log.dropped.get("text", 0) - log.dropped.get("blank", 0)
    if parsed.n_lines and junk / parsed.n_lines > limit:
        flags.append(
            f"{junk} of {parsed.n_lines} lines dropped ({junk / parsed.n_lines:.1%} > {limit:.1%})"
        )
    if log.saturated.any():
        flags.append(f"{np.count_nonzero(log.saturated)} readings outside the sensor band")
    if parsed.n_resets:
        flags.append(f"Arduino clock reset {parsed.n_resets} time(s) in the log")
    return flags


def _events_of_run(parsed: ParsedLog, log: _CalibratedLog, opts: Mapping[str, object]) -> Events:
    """:func:`detect_events` on the stretch of the log that holds the inflation."""
    # After a board reset only the segment holding the inflation's peak is analysed: an
    # earlier stretch may be another run, at another level.
    in_run = np.ones(log.time_s.size, dtype=bool)
    if parsed.n_resets:
        peak = np.argmax(median_filter(log.pressure_kpa, size=5, mode="nearest"))
        in_run = log.segment == log.segment[peak]
    return detect_events(
        log.time_s[in_run],
        log.pressure_kpa[in_run],
        baseline_s=opts["baseline_s"],
        min_rise_kpa=float(opts["min_rise_kpa"]),
        fit_window_s=float(opts["fit_window_s"]),
        min_fit_points=int(opts["min_fit_points"]),
        drop_level=float(opts["drop_level"]),
        onset_min_slope_drop=float(opts["onset_min_slope_drop"]),
        onset_max_se_s=float(opts["onset_max_se_s"]),
        ramp_level=float(opts["ramp_level"]),
        resolution_kpa=_resolution_kpa(opts),
        steady_times=bool(opts["steady_times"]),
    )


def analyse_sample_log(
    path: str | PathLike[str] | None, *, calibration: Mapping[str, object]
) -> tuple[pd.DataFrame, dict[str, object], PressureResult | None]:
    """The ``pressure`` stage of one sample: table, side-file record and the result.

    Parameters
    ----------
    path : path-like or None
        The sample's log; None or "" when the sample sheet names none.
    calibration : mapping
        The ``pressure:`` config block (calibration and event keys together).

    Returns
    -------
    (table, record, result)
        ``table``: ``time_s``, ``pressure_kpa`` (empty without a usable log);
        ``record``: ``log``, ``status``, ``reason`` and :meth:`PressureResult.record`;
        ``result``: the analysis (None without a log or when it could not be read).
        No log flags the sample; an unreadable one fails it; an analysis that failed,
        or raised a flag other than an unresolved onset kink, flags it.
    """
    meta: dict[str, object] = {"log": path, "status": "ok", "reason": ""}
    table = pd.DataFrame(columns=list(PRESSURE_COLUMNS))
    if not path:
        meta.update(status="flagged", reason="no pressure log")
        return table, meta, None
    try:
        result = analyse_log(path, calibration=calibration)
    except (OSError, ValueError) as err:
        meta.update(status="failed", reason=f"pressure log {path}: {err}")
        return table, meta, None
    meta.update(result.record())
    # An unresolved onset kink matters only without a movie: the aligned first
    # detected frame gives the onset (align rule), so it alone does not flag.
    serious = [flag for flag in result.flags if "onset kink" not in flag]
    if not result.ok or serious:
        why = result.reason if not result.ok else "; ".join(serious)
        meta.update(status="flagged", reason=f"pressure log {path}: {why}")
    return result.table, meta, result
