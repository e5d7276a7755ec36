"""Unit conversions between the table boundary (mm, um, ms, min, kPa, psi) and SI.

The data contract names lengths in mm and um, times in s, ms and min, pressures and
moduli in kPa; the physics modules work in SI. Every conversion in the package goes
through one of these functions (or, for a ratio of units such as px per mm, one of the
public factors), so each factor is written once. Each is one multiplication or division,
as array-friendly as its argument.

Rounding: a conversion to the larger unit multiplies by the rounded reciprocal
(``x * 1e-3``) or divides (``x / 1e3``) as its function says; the two differ in the last
bit for about one value in seven, so each function keeps the form its callers used
before it existed (the outputs stay byte-identical).
"""

from __future__ import annotations

__all__ = [
    "KPA_PER_PSI",
    "MS_PER_S",
    "PA_PER_KPA",
    "S_PER_MIN",
    "UM_PER_MM",
    "kpa_to_pa",
    "m_to_mm",
    "m_to_um",
    "min_to_s",
    "mm_to_m",
    "mm_to_um",
    "ms_to_s",
    "pa_to_kpa",
    "psi_to_kpa",
    "s_to_min",
    "s_to_ms",
    "um_to_m",
    "um_to_mm",
    "us_to_s",
]

PA_PER_KPA = 1e3
S_PER_MIN = 60.0
UM_PER_MM = 1e3
MS_PER_S = 1e3
# NIST SP 811: 1 psi = 6.894757 kPa.
KPA_PER_PSI = 6.894757
_MM_PER_M = 1e3
_UM_PER_M = 1e6
_US_PER_S = 1e6


def kpa_to_pa(value):
    """kPa -> Pa."""
    return value * PA_PER_KPA


def pa_to_kpa(value):
    """Pa -> kPa."""
    return value / PA_PER_KPA


def min_to_s(value):
    """Minutes -> seconds."""
    return value * S_PER_MIN


def s_to_min(value):
    """Seconds -> minutes."""
    return value / S_PER_MIN


def mm_to_m(value):
    """Millimetres -> metres."""
    return value * (1.0 / _MM_PER_M)


def m_to_mm(value):
    """Metres -> millimetres."""
    return value * _MM_PER_M


def um_to_m(value):
    """Micrometres -> metres."""
    return value * (1.0 / _UM_PER_M)


def m_to_um(value):
    """Metres -> micrometres."""
    return value * _UM_PER_M


def s_to_ms(value):
    """Seconds -> milliseconds."""
    return value * MS_PER_S


def ms_to_s(value):
    """Milliseconds -> seconds."""
    return value / MS_PER_S


def um_to_mm(value):
    """Micrometres -> millimetres."""
    return value / UM_PER_MM


def mm_to_um(value):
    """Millimetres -> micrometres."""
    return value * UM_PER_MM


def us_to_s(value):
    """Microseconds -> seconds."""
    return value / _US_PER_S


def psi_to_kpa(value):
    """psi -> kPa."""
    return value * KPA_PER_PSI
