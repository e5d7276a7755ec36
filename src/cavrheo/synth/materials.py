"""Synthetic materials-test curves with known truth (uniaxial compression, stress relaxation).

The demo dataset's ``materials/*.csv`` files come from here; ``cavrheo.materials`` must
recover the parameters used to draw them.

Conventions
-----------
- Compression: engineering strain ``strain = 1 - lambda`` (compressive positive) and
  engineering (nominal, force / initial area) stress, compressive positive, of an
  incompressible neo-Hookean solid: ``P = 2 C10 (1/lambda^2 - lambda)``
  (:func:`cavrheo.materials.neo_hookean_engineering_stress_kpa`, the law the fit uses).
- Relaxation: a step strain held from t = 0; ``stress = strain * E(t)`` with the two-term
  Prony series of eq. 9, ``E(t) = E0 (1 - g1 (1 - exp(-t/tau1)) - g2 (1 - exp(-t/tau2)))``
  (= eq. 1 with ``Ei = gi E0``). Small-strain linear viscoelasticity, as the paper's
  Maxwell-Weichert fit (eq. 8) assumes. Sample times are log-spaced from 1 s so both the
  minutes-long and the hours-long mode are resolved.
- Noise: Gaussian, default standard deviation 2 % of the curve's stress range (a load
  cell of a few mN resolution on a 16 mm disc), drawn from the caller's generator.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cavrheo.materials import neo_hookean_engineering_stress_kpa, relaxation_function

__all__ = ["compression_curve", "relaxation_curve"]

# Default noise as a fraction of the clean curve's stress range: a few per cent, like the load-cell
# noise and ripple of a 25 N transducer on soft 16 mm discs (see module docstring).
_NOISE_FRACTION = 0.02


def compression_curve(
    c10_kpa: float,
    *,
    rng: np.random.Generator,
    max_strain: float = 0.6,
    n_points: int = 120,
    noise_kpa: float | None = None,
) -> pd.DataFrame:
    """Noisy uniaxial compression curve of a neo-Hookean gel.

    Parameters
    ----------
    c10_kpa : float
        Neo-Hookean constant C10 (kPa), > 0.
    rng : numpy.random.Generator
        Source of the noise.
    max_strain : float, optional
        Largest engineering strain, in (0, 1).
    n_points : int, optional
        Number of samples, evenly spaced in strain from 0, >= 3.
    noise_kpa : float, optional
        Standard deviation of the additive Gaussian noise (kPa); default 2 % of the clean
        stress range.

    Returns
    -------
    pandas.DataFrame
        Columns ``strain`` (engineering, compressive positive) and ``stress_kpa``
        (engineering, compressive positive).
    """
    if not c10_kpa > 0:
        raise ValueError(f"c10_kpa must be > 0, got {c10_kpa}")
    if not 0 < max_strain < 1:
        raise ValueError(f"max_strain must lie in (0, 1), got {max_strain}")
    if n_points < 3:
        raise ValueError(f"n_points must be >= 3, got {n_points}")
    strain = np.linspace(0.0, max_strain, n_points)
    clean = neo_hookean_engineering_stress_kpa(strain, c10_kpa)
    sd = _NOISE_FRACTION * float(np.ptp(clean)) if noise_kpa is None else float(noise_kpa)
    if sd < 0:
        raise ValueError(f"noise_kpa must be >= 0, got {noise_kpa}")
    stress = clean + rng.normal(0.0, sd, size=n_points)
    return pd.DataFrame({"strain": strain, "stress_kpa": stress})


def relaxation_curve(
    e0_kpa: float,
    g1: float,
    g2: float,
    tau1_s: float,
    tau2_s: float,
    *,
    strain: float,
    rng: np.random.Generator,
    duration_s: float = 14400.0,
    n_points: int = 400,
    noise_kpa: float | None = None,
) -> pd.DataFrame:
    """Noisy stress-relaxation curve of a two-term Prony (Maxwell-Weichert) solid.

    Parameters
    ----------
    e0_kpa : float
        Instantaneous Young's modulus E0 (kPa), > 0.
    g1, g2 : float
        Dimensionless Prony weights ``Ei / E0``; ``g1, g2 >= 0``, ``g1 + g2 < 1``.
    tau1_s, tau2_s : float
        Relaxation times (s), > 0.
    strain : float
        Held engineering strain (the paper holds 0.10).
    rng : numpy.random.Generator
        Source of the noise.
    duration_s : float, optional
        Hold time (s); the paper holds 4 h.
    n_points : int, optional
        Number of samples, log-spaced from 1 s to ``duration_s``, >= 5.
    noise_kpa : float, optional
        Standard deviation of the Gaussian noise (kPa); default 2 % of the clean range.

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s`` (from the step) and ``stress_kpa`` (engineering, compressive
        positive).

    Notes
    -----
    ``stress = strain * E(t)``, E(t) from eq. 9 (equivalently eq. 1 / eq. 8).
    """
    if not e0_kpa > 0:
        raise ValueError(f"e0_kpa must be > 0, got {e0_kpa}")
    if g1 < 0 or g2 < 0 or g1 + g2 >= 1:
        raise ValueError(f"need g1, g2 >= 0 and g1 + g2 < 1, got {g1}, {g2}")
    if not (tau1_s > 0 and tau2_s > 0):
        raise ValueError("tau1_s and tau2_s must be > 0")
    if not strain > 0:
        raise ValueError(f"strain must be > 0, got {strain}")
    if not duration_s > 1.0:
        raise ValueError(f"duration_s must exceed 1 s, got {duration_s}")
    if n_points < 5:
        raise ValueError(f"n_points must be >= 5, got {n_points}")
    time_s = np.geomspace(1.0, duration_s, n_points)
    modulus = e0_kpa * relaxation_function(time_s, (g1, g2), (tau1_s, tau2_s))
    clean = strain * modulus
    sd = _NOISE_FRACTION * float(np.ptp(clean)) if noise_kpa is None else float(noise_kpa)
    if sd < 0:
        raise ValueError(f"noise_kpa must be >= 0, got {noise_kpa}")
    stress = clean + rng.normal(0.0, sd, size=n_points)
    return pd.DataFrame({"time_s": time_s, "stress_kpa": stress})
