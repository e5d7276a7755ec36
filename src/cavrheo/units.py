"""Unit conversions between the table boundary (mm, ms, min, kPa, um) and SI.

The data contract names lengths in mm and um, times in s, ms and min, pressures and
moduli in kPa; the physics modules work in SI. Every conversion in the package goes
through one of these functions, so each factor is written once. Each is one
multiplication or division, as array-friendly as its argument.
"""

from __future__ import annotations

__all__ = [
    "PA_PER_KPA",
    "S_PER_MIN",
    "kpa_to_pa",
    "m_to_mm",
    "m_to_um",
    "min_to_s",
    "mm_to_m",
    "ms_to_s",
    "pa_to_kpa",
    "s_to_min",
    "s_to_ms",
    "um_to_m",
]

PA_PER_KPA = 1e3
S_PER_MIN = 60.0
_MM_PER_M = 1e3
_UM_PER_M = 1e6
_MS_PER_S = 1e3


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
    return value * _MS_PER_S


def ms_to_s(value):
    """Milliseconds -> seconds."""
    return value / _MS_PER_S
