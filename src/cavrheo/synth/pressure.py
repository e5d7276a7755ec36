"""Synthetic Arduino serial-monitor captures of an inflation, with known truth.

The demo dataset's ``pressure/{sample}.txt`` files come from here; ``cavrheo.pressure``
must recover the start of inflation, Pc and the collapse time used to draw them.

Conventions
-----------
- Clock: the Arduino's ``millis()`` since boot. Every time passed in is in seconds on
  that clock; the log's first column is integer milliseconds.
- Pressure (gauge, kPa) as a function of time:

  * ``t < t_start_s``: 0 (syringe pump not yet running).
  * ``t_start_s .. t_onset_s``: linear rise (the needle line is a closed gas volume fed
    at a constant rate) to ``f Pc`` at the cavitation onset, ``f`` drawn from
    U(0.95, 0.97).
  * ``t_onset_s .. t_collapse_s``: a slower, concave rise (the bubble's compliance adds
    to the line's) to exactly ``Pc`` at ``t_collapse_s``: ``P = f Pc + (1 - f) Pc g(s)``,
    ``s = (t - t_onset) / (t_collapse - t_onset)``, ``g(s) = s (2 - a s) / (2 - a)``
    with ``a = 0.8``: the slope falls from 1.67 to 0.33 times its mean over the plateau.
    The plateau's mean slope is kept at most half the ramp's: where ``f`` from
    U(0.95, 0.97) would need a steeper plateau (long ramps, long plateaus), ``f`` is
    raised to ``1 / (1 + 0.5 (t_collapse - t_onset) / (t_onset - t_start))``.
  * ``t > t_collapse_s``: the collapse, ``P = Pc exp(-(t - t_collapse) / tau)``,
    ``tau`` drawn from U(10, 30) ms.

  ``Pc`` is thus the pressure at the collapse time, the peak just before the drop.

  With ``growth_pressure_kpa`` (the demo's ``pressure_model: balance``) the growth
  window instead follows that function of growth time ``t - t_onset_s`` (the spherical
  pressure balance of ``cavrheo.rheometry`` with known mu and eta); the ramp rises to its
  value at the onset and the collapse decays from its value at ``t_collapse_s``, which is
  then Pc.
- Sensor: Honeywell ASDX 0-30 psi gauge, ratiometric, ``Vout = 0.1 Vs + 0.8 Vs P / 30
  psi``; Arduino UNO 10-bit ADC referenced to the same supply:
  ``counts = floor(1024 (Vout / Vs + e / 1024) + z)`` with Gaussian read noise ``e``
  (``noise_counts`` standard deviation, added before quantisation) and a sensor zero
  offset ``z`` (counts, default drawn from U(-3, 3)), clipped to 0..1023. The inverse,
  ``P[kPa] = (N / 1024 - 0.1) 206.843 / 0.8``, makes one count 0.2525 kPa.
- Sampling: nominal times ``t0 + k / sample_rate_hz`` from ``t0 = t_start_s -
  baseline_s``; the pressure is evaluated at those (true) times. The printed stamp is
  ``floor`` of the true time in ms plus a uniform stamp error of ``+/- jitter_ms`` (the
  sketch reads ``millis()`` a variable time from the conversion and serial buffering
  delays it), so stamps are integer, jittered and, at high rates, non-monotonic.
- Junk: a boot banner (``Cavitation rig v1.2``, ``ASDX30PG ready``, a header
  ``millis,counts``) after a few bytes of boot garbage, then at rate ``junk_rate`` per
  data line one of: a blank line, an exact duplicate of the line, a half-written line
  (the line cut inside its stamp or just after the separator, the sample lost), or a
  short burst of binary garbage. Junk never changes a data line's numbers, so the
  truth of every surviving line is exact.
"""

from __future__ import annotations

import numpy as np

from cavrheo.units import psi_to_kpa, s_to_ms

__all__ = [
    "ADC_COUNTS",
    "DEMO_CALIBRATION",
    "counts_to_kpa",
    "pressure_profile_kpa",
    "simulate_arduino_log",
]

DEMO_CALIBRATION: dict[str, object] = {
    "value_unit": "counts",
    "range_psi": 30.0,
    "supply_v": 5.0,
    "band_low": 0.1,
    "band_high": 0.9,
    "adc_bits": 10,
    "adc_ref_v": 5.0,
    "zero_from_baseline": True,
    "max_dropped_fraction": 0.05,
}
"""The demo rig's pressure keys (:data:`cavrheo.pressure.CONFIG_KEYS`): an ASDX 0-30 psi
gauge, 10 %-90 % of a 5 V supply, on a 10-bit ADC referenced to the same 5 V, logged as
counts with a zero offset (see module docstring). The logs are encoded with it; the
shipped ``config/config.yaml`` decodes them with the same values (a test checks the two
agree), and callers outside the workflow pass it to :func:`cavrheo.pressure.analyse_log`."""

ADC_COUNTS = 2 ** int(DEMO_CALIBRATION["adc_bits"])
_RANGE_KPA = psi_to_kpa(float(DEMO_CALIBRATION["range_psi"]))
_BAND_LOW = float(DEMO_CALIBRATION["band_low"])
_BAND_SPAN = float(DEMO_CALIBRATION["band_high"]) - _BAND_LOW
# Plateau curvature a in g(s) = s (2 - a s) / (2 - a) (see module docstring).
_PLATEAU_CURVATURE = 0.8
# Largest plateau mean slope as a fraction of the ramp slope ("rising more slowly").
_MAX_PLATEAU_SLOPE_RATIO = 0.5
_BANNER = ("Cavitation rig v1.2", "ASDX30PG ready", "millis,counts")


def counts_to_kpa(counts: np.ndarray) -> np.ndarray:
    """Gauge pressure (kPa) from 10-bit counts with the default ASDX 0-30 psi calibration."""
    return (np.asarray(counts, dtype=float) / ADC_COUNTS - _BAND_LOW) * _RANGE_KPA / _BAND_SPAN


def pressure_profile_kpa(
    time_s: np.ndarray,
    *,
    t_start_s: float,
    t_onset_s: float,
    t_collapse_s: float,
    pc_kpa: float,
    onset_fraction: float,
    collapse_tau_s: float,
    growth_pressure_kpa=None,
) -> np.ndarray:
    """Noise-free gauge pressure of one inflation (kPa); see the module docstring.

    Parameters
    ----------
    time_s : array_like
        Arduino-clock times (s).
    t_start_s, t_onset_s, t_collapse_s : float
        Start of inflation, cavitation onset and collapse (s).
    pc_kpa : float
        Critical pressure, reached at ``t_collapse_s`` (kPa).
    onset_fraction : float
        ``f``: pressure at the onset as a fraction of ``pc_kpa``.
    collapse_tau_s : float
        Time constant of the exponential drop after the collapse (s).
    growth_pressure_kpa : callable, optional
        Pressure (kPa) as a function of growth time (s) between onset and collapse;
        replaces the plateau, and ``pc_kpa`` / ``onset_fraction`` are then unused.

    Returns
    -------
    numpy.ndarray
        Gauge pressure (kPa), same shape as ``time_s``.
    """
    t = np.asarray(time_s, dtype=float)
    if growth_pressure_kpa is not None:
        p_onset = float(growth_pressure_kpa(0.0))
        pc_kpa = float(growth_pressure_kpa(t_collapse_s - t_onset_s))
        inside = np.clip(t, t_onset_s, t_collapse_s) - t_onset_s
        plateau = np.asarray(growth_pressure_kpa(inside), dtype=float)
    else:
        p_onset = onset_fraction * pc_kpa
        s = (t - t_onset_s) / (t_collapse_s - t_onset_s)
        a = _PLATEAU_CURVATURE
        plateau = p_onset + (pc_kpa - p_onset) * s * (2.0 - a * s) / (2.0 - a)
    ramp = p_onset * (t - t_start_s) / (t_onset_s - t_start_s)
    # Clip the exponent so far-past-collapse times cannot overflow on the unused branch.
    drop = pc_kpa * np.exp(-np.clip(t - t_collapse_s, 0.0, None) / collapse_tau_s)
    return np.select(
        [t < t_start_s, t < t_onset_s, t <= t_collapse_s],
        [np.zeros_like(t), ramp, plateau],
        default=drop,
    )


def _onset_fraction(rng: np.random.Generator, ramp_s: float, plateau_s: float) -> float:
    fraction = rng.uniform(0.95, 0.97)
    # Plateau mean slope / ramp slope = (1 - f)/f * ramp_s / plateau_s; cap it.
    ratio = (1.0 - fraction) / fraction * ramp_s / plateau_s
    if ratio > _MAX_PLATEAU_SLOPE_RATIO:
        fraction = 1.0 / (1.0 + _MAX_PLATEAU_SLOPE_RATIO * plateau_s / ramp_s)
    return fraction


# Long by its 14 documented options; the body is ~25 lines over named steps.
def simulate_arduino_log(
    *,
    t_start_s: float,
    t_onset_s: float,
    t_collapse_s: float,
    pc_kpa: float,
    sample_rate_hz: float,
    rng: np.random.Generator,
    duration_after_s: float = 0.5,
    baseline_s: float | None = None,
    zero_offset_counts: float | None = None,
    noise_counts: float = 0.35,
    banner: bool = True,
    jitter_ms: float = 1.0,
    junk_rate: float = 1e-3,
    growth_pressure_kpa=None,
) -> str:
    """Text of a serial-monitor capture of one inflation, on the Arduino clock.

    Parameters
    ----------
    t_start_s, t_onset_s, t_collapse_s : float
        Start of inflation, cavitation onset, collapse (s since boot), increasing.
    pc_kpa : float
        Critical pressure (gauge, kPa): the pressure at ``t_collapse_s``. Must stay within
        the sensor's 0-30 psi (206.8 kPa) range.
    sample_rate_hz : float
        Logging rate (Hz).
    rng : numpy.random.Generator
        Source of every random draw; equal generators give equal text.
    duration_after_s : float
        Logging time after the collapse (s).
    baseline_s : float, optional
        Length of the pre-inflation baseline (s); default ``t_start_s`` (logging since
        boot). Must not exceed ``t_start_s``.
    zero_offset_counts : float, optional
        Sensor zero offset (counts); default drawn from U(-3, 3).
    noise_counts : float
        Read-noise standard deviation before quantisation (counts).
    banner : bool
        Write the boot banner and header before the data.
    jitter_ms : float
        Half-width of the uniform stamp error (ms).
    junk_rate : float
        Probability per data line of a junk event (blank, duplicate, half-written line,
        binary garbage).
    growth_pressure_kpa : callable, optional
        Pressure (kPa) against growth time (s) in the growth window (module docstring);
        Pc is then its value at the collapse and ``pc_kpa`` only has to lie in range.

    Returns
    -------
    str
        The capture, ``\\n``-terminated lines ``millis,counts`` after the banner.

    Notes
    -----
    The physics, sensor and junk models are in the module docstring. The truth the
    analysis must recover is the arguments: ``t_start_s``, ``t_onset_s``,
    ``t_collapse_s``, ``pc_kpa`` (and ``t_init = t_onset_s - t_start_s``).
    """
    if baseline_s is None:
        baseline_s = t_start_s
    _check_log_arguments(
        t_start_s, t_onset_s, t_collapse_s, pc_kpa, sample_rate_hz, baseline_s,
        duration_after_s, noise_counts, jitter_ms, junk_rate,
    )  # fmt: skip
    fraction = _onset_fraction(rng, t_onset_s - t_start_s, t_collapse_s - t_onset_s)
    tau_s = rng.uniform(0.010, 0.030)
    if zero_offset_counts is None:
        zero_offset_counts = rng.uniform(-3.0, 3.0)

    t0 = t_start_s - baseline_s
    n = int(np.floor((t_collapse_s + duration_after_s - t0) * sample_rate_hz)) + 1
    time_s = t0 + np.arange(n) / sample_rate_hz
    p_kpa = pressure_profile_kpa(
        time_s,
        t_start_s=t_start_s,
        t_onset_s=t_onset_s,
        t_collapse_s=t_collapse_s,
        pc_kpa=pc_kpa,
        onset_fraction=fraction,
        collapse_tau_s=tau_s,
        growth_pressure_kpa=growth_pressure_kpa,
    )
    lines = _sensor_lines(time_s, p_kpa, zero_offset_counts, noise_counts, jitter_ms, rng)
    return "\n".join(_with_junk(lines, banner=banner, junk_rate=junk_rate, rng=rng)) + "\n"


def _check_log_arguments(
    t_start_s, t_onset_s, t_collapse_s, pc_kpa, sample_rate_hz, baseline_s,
    duration_after_s, noise_counts, jitter_ms, junk_rate,
) -> None:  # fmt: skip
    """ValueError naming the first argument of :func:`simulate_arduino_log` out of range."""
    if not 0.0 <= t_start_s < t_onset_s < t_collapse_s:
        raise ValueError("need 0 <= t_start_s < t_onset_s < t_collapse_s (s)")
    if not 0.0 < pc_kpa < _RANGE_KPA:
        raise ValueError(f"pc_kpa must lie in (0, {_RANGE_KPA:.1f}) kPa, got {pc_kpa}")
    if not sample_rate_hz > 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
    if not 0.0 <= baseline_s <= t_start_s:
        raise ValueError(f"baseline_s must lie in [0, t_start_s={t_start_s}] s, got {baseline_s}")
    if duration_after_s < 0 or noise_counts < 0 or jitter_ms < 0:
        raise ValueError("duration_after_s, noise_counts and jitter_ms must be >= 0")
    if not 0.0 <= junk_rate < 1.0:
        raise ValueError(f"junk_rate must lie in [0, 1), got {junk_rate}")


def _sensor_lines(
    time_s: np.ndarray,
    p_kpa: np.ndarray,
    zero_offset_counts: float,
    noise_counts: float,
    jitter_ms: float,
    rng: np.random.Generator,
) -> list[str]:
    """``millis,counts`` lines: the ratiometric sensor with read noise, the ADC's floor
    and the truncating millis() clock with its jitter."""
    n = time_s.size
    analog = ADC_COUNTS * (_BAND_LOW + _BAND_SPAN * p_kpa / _RANGE_KPA) + zero_offset_counts
    counts = np.floor(analog + rng.normal(0.0, noise_counts, n)).clip(0, ADC_COUNTS - 1)
    stamp_ms = np.floor(s_to_ms(time_s) + rng.uniform(-jitter_ms, jitter_ms, n))
    stamp_ms = stamp_ms.clip(0, None).astype(np.int64)
    return [
        f"{m},{c}" for m, c in zip(stamp_ms.tolist(), counts.astype(np.int64).tolist(), strict=True)
    ]


def _with_junk(
    lines: list[str], *, banner: bool, junk_rate: float, rng: np.random.Generator
) -> list[str]:
    """The boot banner, then the lines with junk events (blank, duplicate, half-written
    line, binary garbage) at ``junk_rate`` per line."""
    out: list[str] = []
    if banner:
        garbage = rng.integers(128, 256, rng.integers(2, 8))
        out.append("".join(map(chr, garbage.tolist())) + _BANNER[0])
        out.extend(_BANNER[1:])
    kinds = rng.random(len(lines))
    junk_at = np.flatnonzero(kinds < junk_rate)
    junk_kind = rng.integers(0, 4, junk_at.size)
    cut_frac = rng.random(junk_at.size)
    previous = 0
    for i, kind, frac in zip(junk_at.tolist(), junk_kind.tolist(), cut_frac.tolist(), strict=True):
        out.extend(lines[previous:i])
        line = lines[i]
        if kind == 0:
            out.extend(("", line))
        elif kind == 1:
            out.extend((line, line))
        elif kind == 2:
            # Cut inside the stamp or right after the separator: the value is never
            # partially written, so the line cannot parse as a (wrong) sample.
            sep = line.index(",")
            out.append(line[: 1 + int(frac * sep)])
        else:
            out.extend(("".join(map(chr, rng.integers(0, 32, 5).tolist())), line))
        previous = i + 1
    out.extend(lines[previous:])
    return out
