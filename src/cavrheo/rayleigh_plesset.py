"""Modified Rayleigh-Plesset equation (eq. 14-16): the stress terms and the pressure balance.

Eq. 14, multiplied by the density rho, reads

    rho (R Rddot + 1.5 Rdot^2) = (p_B - p_inf) - 4 eta Rdot / R - 2 S / R - E_NH,

with the neo-Hookean elastic term (eq. 15, mu = 2 C10)

    E_NH = mu/2 [5 - 4 (R0/R) - (R0/R)^4]

and the gas pressure of a closed bubble (eq. 16) ``p_B = p_v + p_G0 (R0/R)^(3k)``.

Sign convention.  Every term is reported as a stress in Pa with the sign it has on the
right-hand side of

    p_B - p_inf = inertia + viscous + surface + elastic,

i.e. the pressure excess inside the bubble over the far field that each mechanism needs:
inertia ``rho (R Rddot + 1.5 Rdot^2)`` (negative while the bubble decelerates),
viscous ``4 eta Rdot / R``, surface ``2 S / R``, elastic ``E_NH``. ``eta`` is the dynamic
viscosity (the paper's ``rho nu_L``; E''/omega from DMA).

Gauge pressure.  The far field is at atmospheric pressure (the paper's p_inf), so
``p_B - p_inf`` is exactly the gauge pressure inside the bubble. In needle injection the
bubble is fed from the line, so its pressure is the measured (gauge) line pressure, not
the polytropic law of a closed bubble: the gas term ``gas_pa`` (absolute, Pa) is returned
for reference and does not enter :func:`pressure_balance`. Losses in the needle between
the sensor and the tip are neglected (they would appear as a positive residual).

Inertia is small in this regime (R ~ 2 mm, Rdot ~ 0.07 m/s gives rho Rdot^2 ~ 5 Pa), so the
balance tests the material model (elastic + viscous), not inertia.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from cavrheo.units import pa_to_kpa

__all__ = ["neo_hookean_elastic_pa", "pressure_balance", "rp_terms"]

_TERMS = ("inertia_pa", "viscous_pa", "surface_pa", "elastic_pa")


def neo_hookean_elastic_pa(radius_m: ArrayLike, r0_m: float, mu_pa: float) -> np.ndarray:
    """Neo-Hookean elastic stress of a spherical cavity, eq. 15, Pa.

    Parameters
    ----------
    radius_m : array_like
        Cavity radius R, m (> 0).
    r0_m : float
        Stress-free radius R0, m.
    mu_pa : float
        Shear modulus ``mu = 2 C10``, Pa.

    Returns
    -------
    ndarray
        ``mu/2 [5 - 4 (R0/R) - (R0/R)^4]``; 0 at R = R0 and 2.5 mu = 5E/6 as R/R0 -> inf
        (incompressible, E = 3 mu): the elastic cavitation limit.
    """
    inv = r0_m / np.asarray(radius_m, dtype=float)
    return 0.5 * mu_pa * (5.0 - 4.0 * inv - inv**4)


# Long by its numpydoc (each stress term's formula and units); the body is ~40 lines.
def rp_terms(
    time_s: ArrayLike,
    radius_m: ArrayLike,
    velocity_m_s: ArrayLike,
    accel_m_s2: ArrayLike,
    *,
    r0_m: float,
    mu_pa: float,
    eta_pa_s: float,
    surface_tension_n_m: float,
    density_kg_m3: float,
    p_g0_pa: float,
    p_v_pa: float,
    polytropic_k: float,
) -> pd.DataFrame:
    """Stress terms of the modified Rayleigh-Plesset equation along a radius history.

    Parameters
    ----------
    time_s : array_like
        Time, s.
    radius_m, velocity_m_s, accel_m_s2 : array_like
        R (m, > 0), Rdot (m/s), Rddot (m/s^2) at those times, e.g. from the growth law.
    r0_m : float
        Reference (stress-free) radius R0, m; the workflow uses the growth-law R0.
    mu_pa : float
        Shear modulus ``mu = 2 C10``, Pa.
    eta_pa_s : float
        Dynamic viscosity, Pa s.
    surface_tension_n_m : float
        Surface tension S, N/m.
    density_kg_m3 : float
        Gel density, kg/m^3.
    p_g0_pa : float
        Gas pressure at R0, Pa absolute (the workflow: ``rayleigh_plesset: p_g0_kpa``).
    p_v_pa : float
        Vapour pressure, Pa (``rayleigh_plesset: p_v_kpa``).
    polytropic_k : float
        Polytropic exponent (1: isothermal).

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s``, ``inertia_pa`` = rho (R Rddot + 1.5 Rdot^2),
        ``viscous_pa`` = 4 eta Rdot / R, ``surface_pa`` = 2 S / R,
        ``elastic_pa`` = E_NH (eq. 15), ``gas_pa`` = p_v + p_G0 (R0/R)^(3k) (eq. 16,
        absolute). Signs as in the module docstring.

    Notes
    -----
    Eq. 14-16 of the paper, multiplied through by rho.
    """
    t = np.asarray(time_s, dtype=float)
    arrays = {
        "radius_m": np.asarray(radius_m, dtype=float),
        "velocity_m_s": np.asarray(velocity_m_s, dtype=float),
        "accel_m_s2": np.asarray(accel_m_s2, dtype=float),
    }
    if t.ndim != 1:
        raise ValueError(f"time_s must be 1-D, got shape {t.shape}")
    for name, arr in arrays.items():
        if arr.shape != t.shape:
            raise ValueError(f"{name} has shape {arr.shape}, time_s has {t.shape}")
    r, v, a = arrays["radius_m"], arrays["velocity_m_s"], arrays["accel_m_s2"]
    if np.any(~(r > 0)):
        raise ValueError("radius_m must be > 0 everywhere")
    positive = {"r0_m": r0_m, "density_kg_m3": density_kg_m3}
    non_negative = {
        "mu_pa": mu_pa,
        "eta_pa_s": eta_pa_s,
        "surface_tension_n_m": surface_tension_n_m,
        "p_g0_pa": p_g0_pa,
        "p_v_pa": p_v_pa,
        "polytropic_k": polytropic_k,
    }
    for name, value in positive.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    for name, value in non_negative.items():
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    return pd.DataFrame(
        {
            "time_s": t,
            "inertia_pa": density_kg_m3 * (r * a + 1.5 * v**2),
            "viscous_pa": 4.0 * eta_pa_s * v / r,
            "surface_pa": 2.0 * surface_tension_n_m / r,
            "elastic_pa": neo_hookean_elastic_pa(r, r0_m, mu_pa),
            "gas_pa": p_v_pa + p_g0_pa * (r0_m / r) ** (3.0 * polytropic_k),
        }
    )


def pressure_balance(
    rp_terms_df: pd.DataFrame, measured_pressure_kpa: ArrayLike
) -> tuple[pd.DataFrame, dict]:
    """Compare the measured gauge pressure in the bubble with the sum of the RP terms.

    Parameters
    ----------
    rp_terms_df : pandas.DataFrame
        Output of :func:`rp_terms`.
    measured_pressure_kpa : array_like
        Measured gauge pressure (bubble minus atmosphere), kPa, at the times of
        ``rp_terms_df`` (already aligned and interpolated); NaN where missing.

    Returns
    -------
    table : pandas.DataFrame
        ``time_s``, ``pressure_kpa`` (measured), ``sum_kpa`` = (inertia + viscous +
        surface + elastic) / 1000, ``residual_kpa`` = measured - sum.
    summary : dict
        ``rms_residual_kpa``, ``mean_residual_kpa`` over the finite rows, ``n_points``.

    Notes
    -----
    Eq. 14 with ``p_B - p_inf`` = measured gauge pressure (module docstring). A positive
    residual means the material needs less pressure than was measured (or the needle
    loses some); the gas term is not part of the sum.
    """
    missing = [c for c in ("time_s", *_TERMS) if c not in rp_terms_df.columns]
    if missing:
        raise ValueError(f"rp_terms_df lacks columns {missing}")
    p = np.asarray(measured_pressure_kpa, dtype=float)
    if p.shape != (len(rp_terms_df),):
        raise ValueError(
            f"measured_pressure_kpa has shape {p.shape}, expected ({len(rp_terms_df)},)"
        )
    total_kpa = pa_to_kpa(rp_terms_df[list(_TERMS)].sum(axis=1).to_numpy())
    resid = p - total_kpa
    table = pd.DataFrame(
        {
            "time_s": rp_terms_df["time_s"].to_numpy(),
            "pressure_kpa": p,
            "sum_kpa": total_kpa,
            "residual_kpa": resid,
        }
    )
    good = np.isfinite(resid)
    n = int(good.sum())
    summary = {
        "rms_residual_kpa": float(np.sqrt(np.mean(resid[good] ** 2))) if n else float("nan"),
        "mean_residual_kpa": float(np.mean(resid[good])) if n else float("nan"),
        "n_points": n,
    }
    return table, summary
