"""Robust scale: the median absolute deviation as a Gaussian standard deviation."""

from __future__ import annotations

import numpy as np

__all__ = ["MAD_TO_SD", "robust_sd"]

# 1 / Phi^-1(3/4): the MAD of a Gaussian sample times this is its standard deviation.
MAD_TO_SD = 1.4826


def robust_sd(values) -> float:
    """``MAD_TO_SD * median(|x - median(x)|)`` of a 1D array (same units as ``values``)."""
    x = np.asarray(values, dtype=float)
    return MAD_TO_SD * float(np.median(np.abs(x - np.median(x))))
