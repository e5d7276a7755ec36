"""Material fits: neo-Hookean C10 from compression, two-term Prony series from relaxation.

Tables 1 and 2 of the paper.

Conventions
-----------
- Compression data are engineering strain (compressive positive) and engineering
  (nominal, force over initial area) stress, compressive positive, as the instrument
  reports them and as the data contract names them. The fit is to the **engineering**
  stress, ``P = 2 C10 (1/lambda^2 - lambda)``, ``lambda = 1 - strain`` (eq. 6 divided by
  the stretch; the paper computes engineering stress and fits it). ``stress_measure=
  "cauchy"`` fits eq. 6 itself, for data already converted to true stress.
- The model is linear in C10, so the least-squares fit is closed form and its standard
  error is the ordinary-least-squares one. ``r2 = 1 - SSR/SST`` and ``rmse_kpa`` is
  eq. 7, both on the fitted stress measure.
- Relaxation: a held step strain ``strain``; ``stress = strain * E(t)`` with
  ``E(t) = E_inf + E1 exp(-t/tau1) + E2 exp(-t/tau2)`` (eq. 1, eq. 8), ``E0 = E_inf + E1
  + E2``, ``gi = Ei/E0`` (eq. 9). ``tau1 < tau2`` by convention (1 = fast mode). The fit
  is variable projection: the three moduli are a non-negative linear least-squares
  problem for given relaxation times, the two log-times are searched on a grid and then
  refined. Time zero is the end of the loading ramp; points at ``t < 0`` are rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, nnls

from cavrheo.units import kpa_to_pa, min_to_s, s_to_min

__all__ = [
    "NeoHookeanFit",
    "PronyFit",
    "fit_materials_table",
    "fit_neo_hookean",
    "fit_prony",
    "fitted_gel_materials",
    "material_curves",
    "neo_hookean_engineering_stress_kpa",
    "neo_hookean_nominal_stress",
    "prony_modulus_kpa",
    "relaxation_function",
    "shear_modulus_pa",
]


@dataclass(frozen=True)
class NeoHookeanFit:
    """Result of :func:`fit_neo_hookean` (kPa; NaN where ``ok`` is False)."""

    ok: bool
    reason: str
    c10_kpa: float
    c10_se_kpa: float
    r2: float
    rmse_kpa: float
    stress_measure: str = "engineering"
    n_points: int = 0


@dataclass(frozen=True)
class PronyFit:
    """Result of :func:`fit_prony` (moduli in kPa, times in s; NaN where ``ok`` is False)."""

    ok: bool
    reason: str
    e_inf_kpa: float
    e1_kpa: float
    e2_kpa: float
    tau1_s: float
    tau2_s: float
    g1: float
    g2: float
    r2: float
    rmse_kpa: float = float("nan")
    n_points: int = 0
    tau1_se_s: float = float("nan")
    tau2_se_s: float = float("nan")
    g1_se: float = float("nan")
    g2_se: float = float("nan")

    @property
    def e0_kpa(self) -> float:
        """Instantaneous modulus ``E0 = E_inf + E1 + E2`` (kPa)."""
        return self.e_inf_kpa + self.e1_kpa + self.e2_kpa


# ------------------------------------------------------------------ constitutive laws


def neo_hookean_nominal_stress(stretch, c10):
    """Nominal stress of incompressible neo-Hookean uniaxial loading, tension positive.

    ``P = 2 C10 (lambda - 1/lambda^2)``: eq. 6 (Cauchy stress) divided by the stretch
    (the cross-section grows by ``1/lambda``). Stress in the units of ``c10``.
    """
    lam = np.asarray(stretch, dtype=float)
    return 2.0 * c10 * (lam - 1.0 / lam**2)


def neo_hookean_engineering_stress_kpa(strain, c10_kpa: float) -> np.ndarray:
    """Engineering stress of an incompressible neo-Hookean solid in uniaxial compression.

    Parameters
    ----------
    strain : array_like
        Engineering strain, compressive positive, ``0 <= strain < 1``.
    c10_kpa : float
        Neo-Hookean constant C10 (kPa); shear modulus ``mu = 2 C10``.

    Returns
    -------
    numpy.ndarray
        Engineering (nominal) stress, compressive positive (kPa):
        ``P = 2 C10 (1/lambda^2 - lambda)``, ``lambda = 1 - strain``, the sign of
        :func:`neo_hookean_nominal_stress` flipped as the instrument reports it.
    """
    strain = np.asarray(strain, dtype=float)
    if np.any(strain < 0) or np.any(strain >= 1):
        raise ValueError("strain must lie in [0, 1) (engineering, compressive positive)")
    return -neo_hookean_nominal_stress(1.0 - strain, c10_kpa)


def relaxation_function(t_s, prony_g, prony_tau_s) -> np.ndarray:
    """Normalised relaxation modulus ``E(t)/E0 = 1 - sum g_i (1 - exp(-t/tau_i))`` (eq. 9)."""
    t = np.asarray(t_s, dtype=float)
    out = np.ones_like(t)
    for g, tau in zip(prony_g, prony_tau_s, strict=True):
        out = out - g * (1.0 - np.exp(-t / tau))
    return out


def shear_modulus_pa(c10_kpa: float) -> float:
    """Shear modulus ``mu = 2 C10`` (Pa) of an incompressible neo-Hookean gel, C10 in kPa."""
    return kpa_to_pa(2.0 * c10_kpa)


def _clean_pairs(x, y, xname: str, yname: str) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"{xname} and {yname} differ in length: {x.size} vs {y.size}")
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def _goodness(y: np.ndarray, model: np.ndarray) -> tuple[float, float]:
    ssr = float(np.sum((y - model) ** 2))
    sst = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - ssr / sst if sst > 0 else float("nan")
    return r2, float(np.sqrt(ssr / y.size))


def fit_neo_hookean(
    strain,
    stress_kpa,
    *,
    stress_measure: str = "engineering",
    min_points: int = 5,
) -> NeoHookeanFit:
    """Fit the incompressible neo-Hookean constant C10 to a uniaxial compression curve.

    Parameters
    ----------
    strain : array_like
        Engineering strain, compressive positive, in [0, 1).
    stress_kpa : array_like
        Stress (kPa), compressive positive; engineering unless ``stress_measure="cauchy"``.
    stress_measure : {"engineering", "cauchy"}, optional
        Which stress the data are (and the fit uses).
    min_points : int, optional
        Fewest finite points accepted.

    Returns
    -------
    NeoHookeanFit
        ``c10_kpa`` with its OLS standard error, ``r2`` and ``rmse_kpa`` (eq. 7).

    Notes
    -----
    Engineering: ``P = 2 C10 (1/lambda^2 - lambda)``; Cauchy (eq. 6, compression
    positive): ``sigma = 2 C10 (1/lambda - lambda^2)``; ``lambda = 1 - strain``.
    """
    if stress_measure not in ("engineering", "cauchy"):
        raise ValueError(
            f"stress_measure must be 'engineering' or 'cauchy', got {stress_measure!r}"
        )
    x, y = _clean_pairs(strain, stress_kpa, "strain", "stress_kpa")

    def fail(reason: str) -> NeoHookeanFit:
        nan = float("nan")
        return NeoHookeanFit(False, reason, nan, nan, nan, nan, stress_measure, int(x.size))

    if x.size < min_points:
        return fail(f"only {x.size} finite points (need {min_points})")
    if np.any(x < 0) or np.any(x >= 1):
        return fail("strain outside [0, 1): expected engineering strain, compressive positive")
    if np.ptp(x) <= 0:
        return fail("strain does not vary")
    if stress_measure == "engineering":
        basis = neo_hookean_engineering_stress_kpa(x, 1.0)
    else:
        stretch = 1.0 - x
        basis = 2.0 * (1.0 / stretch - stretch**2)
    c10 = float(basis @ y / (basis @ basis))
    model = c10 * basis
    dof = max(x.size - 1, 1)
    se = float(np.sqrt(np.sum((y - model) ** 2) / dof / (basis @ basis)))
    r2, rmse = _goodness(y, model)
    if not c10 > 0:
        return fail(f"fitted C10 = {c10:.3g} kPa is not positive")
    return NeoHookeanFit(True, "", c10, se, r2, rmse, stress_measure, int(x.size))


def prony_modulus_kpa(time_s, e_inf_kpa, e1_kpa, e2_kpa, tau1_s, tau2_s) -> np.ndarray:
    """Two-term Prony relaxation modulus ``E(t)`` (kPa), eq. 1."""
    t = np.asarray(time_s, dtype=float)
    return e_inf_kpa + e1_kpa * np.exp(-t / tau1_s) + e2_kpa * np.exp(-t / tau2_s)


def _prony_design(t: np.ndarray, tau1: float, tau2: float, strain: float) -> np.ndarray:
    return strain * np.column_stack([np.ones_like(t), np.exp(-t / tau1), np.exp(-t / tau2)])


def _prony_grid_search(t, y, strain, grid) -> tuple[np.ndarray, float, float]:
    """Best (moduli, tau1, tau2) over pairs tau1 < tau2 of the grid (non-negative moduli)."""

    def projected(tau1: float, tau2: float) -> tuple[np.ndarray, float]:
        moduli, rnorm = nnls(_prony_design(t, tau1, tau2, strain), y)
        return moduli, rnorm

    best = (np.inf, grid[0], grid[-1])
    for i, tau1 in enumerate(grid[:-1]):
        for tau2 in grid[i + 1 :]:
            _, rnorm = projected(tau1, tau2)
            if rnorm < best[0]:
                best = (rnorm, tau1, tau2)
    _, tau1_0, tau2_0 = best
    moduli0, _ = projected(tau1_0, tau2_0)
    return moduli0, tau1_0, tau2_0


def _prony_refine(t, y, strain, moduli0, tau1_0, tau2_0, lo, hi) -> tuple[float, ...]:
    """(E_inf, E1, E2, tau1, tau2) refined from the grid start, log-times within one
    e-fold of the search range, ``tau1 <= tau2``."""
    scale = max(float(np.max(np.abs(y))) / strain, 1e-12)
    x0 = np.r_[moduli0 / scale, np.log(tau1_0), np.log(tau2_0)]

    def residual(p: np.ndarray) -> np.ndarray:
        e = p[:3] * scale
        return (_prony_design(t, np.exp(p[3]), np.exp(p[4]), strain) @ e - y) / scale

    lower = [0.0, 0.0, 0.0, np.log(lo) - 1.0, np.log(lo) - 1.0]
    upper = [np.inf, np.inf, np.inf, np.log(hi) + 1.0, np.log(hi) + 1.0]
    x0 = np.clip(x0, np.array(lower) + 1e-12, np.array(upper) - 1e-12)
    sol = least_squares(residual, x0, bounds=(lower, upper), x_scale="jac", method="trf")
    e_inf, e1, e2 = (sol.x[:3] * scale).tolist()
    tau1, tau2 = float(np.exp(sol.x[3])), float(np.exp(sol.x[4]))
    if tau1 > tau2:
        tau1, tau2, e1, e2 = tau2, tau1, e2, e1
    return e_inf, e1, e2, tau1, tau2


def fit_prony(
    time_s,
    stress_kpa,
    *,
    strain: float,
    n_grid: int = 40,
    min_points: int = 8,
) -> PronyFit:
    """Fit a two-term Prony series (Maxwell-Weichert model) to a stress-relaxation curve.

    Parameters
    ----------
    time_s : array_like
        Time since the strain step (s), >= 0.
    stress_kpa : array_like
        Engineering stress (kPa), compressive positive.
    strain : float
        Held strain (engineering, > 0); the paper holds 0.10.
    n_grid : int, optional
        Grid points per log-relaxation-time axis for the global search.
    min_points : int, optional
        Fewest finite points accepted.

    Returns
    -------
    PronyFit
        Moduli (kPa), relaxation times (s, ``tau1 < tau2``), ``g1``, ``g2`` (eq. 9),
        ``r2`` and ``rmse_kpa`` of the stress, asymptotic standard errors of the times
        and weights (Gauss-Newton covariance, delta method).

    Notes
    -----
    ``stress = strain (E_inf + E1 exp(-t/tau1) + E2 exp(-t/tau2))`` (eq. 8).
    The searched times span from the first sample spacing to ten times the record
    length; a relaxation time the record cannot resolve is reported as a failed fit.
    """
    if not strain > 0:
        raise ValueError(f"strain must be > 0, got {strain}")
    t, y = _clean_pairs(time_s, stress_kpa, "time_s", "stress_kpa")

    def fail(reason: str) -> PronyFit:
        nan = float("nan")
        return PronyFit(False, reason, nan, nan, nan, nan, nan, nan, nan, nan, nan, int(t.size))

    if t.size < min_points:
        return fail(f"only {t.size} finite points (need {min_points})")
    if np.any(t < 0):
        return fail("negative times: time_s must start at the strain step")
    order = np.argsort(t)
    t, y = t[order], y[order]
    span = float(t[-1] - t[0])
    if span <= 0:
        return fail("time does not vary")
    positive_dt = np.diff(t)[np.diff(t) > 0]
    lo = max(float(positive_dt.min()), span * 1e-5)
    hi = 10.0 * float(t[-1])
    # Variable projection: the moduli are linear given the times, so search the times
    # on a log grid, then refine all five by bounded least squares.
    moduli0, tau1_0, tau2_0 = _prony_grid_search(t, y, strain, np.geomspace(lo, hi, n_grid))
    e_inf, e1, e2, tau1, tau2 = _prony_refine(t, y, strain, moduli0, tau1_0, tau2_0, lo, hi)
    model = _prony_design(t, tau1, tau2, strain) @ np.array([e_inf, e1, e2])
    r2, rmse = _goodness(y, model)
    e0 = e_inf + e1 + e2
    if not e0 > 0:
        return fail("fitted instantaneous modulus is not positive")
    se = _prony_standard_errors(t, y - model, strain, e_inf, e1, e2, tau1, tau2)
    result = PronyFit(
        True, "", e_inf, e1, e2, tau1, tau2, e1 / e0, e2 / e0, r2, rmse, int(t.size), *se
    )
    # A mode faster than the sampling or slower than the record is not identified by
    # the data; report it rather than hand back a number the curve does not support.
    if tau1 < lo * 1.01 or tau2 > hi / 1.01 or min(e1, e2) < 1e-3 * e0:
        why = "a relaxation mode is not resolved by the record (time at the search bound or zero weight)"
        return replace(result, ok=False, reason=why)
    return result


def _prony_standard_errors(t, resid, strain, e_inf, e1, e2, tau1, tau2) -> tuple[float, ...]:
    """Asymptotic standard errors (tau1, tau2, g1, g2) from the Gauss-Newton covariance
    ``s^2 (J^T J)^-1`` in (E_inf, E1, E2, ln tau1, ln tau2), mapped by the delta method."""
    x1, x2 = np.exp(-t / tau1), np.exp(-t / tau2)
    jac = strain * np.column_stack(
        [np.ones_like(t), x1, x2, e1 * t / tau1 * x1, e2 * t / tau2 * x2]
    )
    dof = t.size - 5
    if dof <= 0:
        return (float("nan"),) * 4
    try:
        cov = np.linalg.inv(jac.T @ jac) * float(resid @ resid) / dof
    except np.linalg.LinAlgError:
        return (float("nan"),) * 4
    e0 = e_inf + e1 + e2
    grad_g1 = np.array([-e1, e0 - e1, -e1, 0.0, 0.0]) / e0**2
    grad_g2 = np.array([-e2, -e2, e0 - e2, 0.0, 0.0]) / e0**2
    return (
        tau1 * float(np.sqrt(cov[3, 3])),
        tau2 * float(np.sqrt(cov[4, 4])),
        float(np.sqrt(grad_g1 @ cov @ grad_g1)),
        float(np.sqrt(grad_g2 @ cov @ grad_g2)),
    )


_NEEDED_COLUMNS = {"compression": ("strain", "stress_kpa"), "relaxation": ("time_s", "stress_kpa")}


def _read_curve(path: Path, test: str) -> tuple[pd.DataFrame | None, str]:
    """A materials curve and "", or what is there and the reason naming the file."""
    curve, reason = None, ""
    try:
        curve = pd.read_csv(path)
        lacking = set(_NEEDED_COLUMNS[test]) - set(curve.columns)
        if lacking:
            reason = f"{path}: missing column(s) {sorted(lacking)}"
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        reason = f"{path}: cannot read ({exc.__class__.__name__}: {exc})"
    return curve, reason


def _table1_row(path: Path, curve: pd.DataFrame | None, reason: str) -> dict:
    """Table 1 columns of one compression curve (NaN with the reason when unreadable)."""
    if reason:
        fit = NeoHookeanFit(False, reason, *([float("nan")] * 4))
    else:
        fit = fit_neo_hookean(curve["strain"], curve["stress_kpa"])
        if not fit.ok:
            reason = f"{path}: {fit.reason}"
    return {
        "c10_kpa": fit.c10_kpa,
        "r2": fit.r2,
        "rmse_kpa": fit.rmse_kpa,
        "c10_se_kpa": fit.c10_se_kpa,
        "ok": fit.ok,
        "reason": reason,
    }


def _table2_row(path: Path, curve: pd.DataFrame | None, reason: str, held_strain: float) -> dict:
    """Table 2 columns of one relaxation curve (NaN with the reason when unreadable)."""
    if reason:
        pf = PronyFit(False, reason, *([float("nan")] * 8))
    else:
        pf = fit_prony(curve["time_s"], curve["stress_kpa"], strain=held_strain)
        if not pf.ok:
            reason = f"{path}: {pf.reason}"
    return {
        "g1": pf.g1,
        "g2": pf.g2,
        "tau1_min": s_to_min(pf.tau1_s),
        "tau2_min": s_to_min(pf.tau2_s),
        "e_inf_kpa": pf.e_inf_kpa,
        "e1_kpa": pf.e1_kpa,
        "e2_kpa": pf.e2_kpa,
        "r2": pf.r2,
        "tau1_se_min": s_to_min(pf.tau1_se_s),
        "tau2_se_min": s_to_min(pf.tau2_se_s),
        "g1_se": pf.g1_se,
        "g2_se": pf.g2_se,
        "ok": pf.ok,
        "reason": reason,
    }


def fit_materials_table(
    materials: pd.DataFrame,
    base_dir: str | Path,
    *,
    held_strain: float,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fit every compression and relaxation curve of a ``materials.tsv`` sheet.

    Parameters
    ----------
    materials : pandas.DataFrame
        Columns ``gel``, ``specimen``, ``test`` (``compression`` or ``relaxation``),
        ``path`` (CSV relative to ``base_dir``).
    base_dir : str or Path
        Folder the paths are relative to.
    held_strain : float
        Strain held in the relaxation tests (engineering, e.g. 0.10).

    Returns
    -------
    table1 : pandas.DataFrame
        One row per compression curve: ``gel``, ``specimen``, ``c10_kpa``, ``r2``,
        ``rmse_kpa``, plus ``c10_se_kpa``, ``ok``, ``reason``.
    table2 : pandas.DataFrame
        One row per relaxation curve: ``gel``, ``specimen``, ``g1``, ``g2``,
        ``tau1_min``, ``tau2_min``, ``e_inf_kpa``, ``e1_kpa``, ``e2_kpa``, ``r2``, plus
        standard errors ``tau1_se_min``, ``tau2_se_min``, ``g1_se``, ``g2_se``, ``ok``,
        ``reason``.

    Notes
    -----
    A missing or malformed CSV gives a row with ``ok=False`` and a reason naming the
    file; it does not stop the other rows.
    """
    missing = {"gel", "specimen", "test", "path"} - set(materials.columns)
    if missing:
        raise ValueError(f"materials table lacks column(s) {sorted(missing)}")
    bad = set(materials["test"]) - {"compression", "relaxation"}
    if bad:
        raise ValueError(f"unknown test kind(s) {sorted(bad)}: use compression or relaxation")
    base = Path(base_dir)
    rows1: list[dict] = []
    rows2: list[dict] = []
    for rec in materials.itertuples(index=False):
        key = {"gel": rec.gel, "specimen": rec.specimen}
        path = base / str(rec.path)
        curve, reason = _read_curve(path, rec.test)
        if rec.test == "compression":
            rows1.append(key | _table1_row(path, curve, reason))
        else:
            rows2.append(key | _table2_row(path, curve, reason, held_strain))
    cols1 = ["gel", "specimen", "c10_kpa", "r2", "rmse_kpa", "c10_se_kpa", "ok", "reason"]
    cols2 = ["gel", "specimen", "g1", "g2", "tau1_min", "tau2_min", "e_inf_kpa", "e1_kpa"]
    cols2 += ["e2_kpa", "r2", "tau1_se_min", "tau2_se_min", "g1_se", "g2_se", "ok", "reason"]
    return pd.DataFrame(rows1, columns=cols1), pd.DataFrame(rows2, columns=cols2)


def fitted_gel_materials(
    gels, table1: pd.DataFrame, table2: pd.DataFrame
) -> dict[str, dict[str, object]]:
    """Per gel, the mean of its successful fits: what ``use_fitted_materials`` applies.

    Returns ``gel -> {"c10_kpa", "n_compression"[, "prony": {g1, g2, tau1_min,
    tau2_min}]}`` (``c10_kpa`` NaN without a good compression fit; no ``prony`` without
    a good relaxation fit).
    """
    fitted: dict[str, dict[str, object]] = {}
    for gel in gels:
        c10 = table1.loc[(table1["gel"] == gel) & table1["ok"], "c10_kpa"]
        prony = table2.loc[(table2["gel"] == gel) & table2["ok"]]
        fitted[gel] = {"c10_kpa": c10.mean(), "n_compression": len(c10)}
        if len(prony):
            fitted[gel]["prony"] = {
                k: prony[k].mean() for k in ("g1", "g2", "tau1_min", "tau2_min")
            }
    return fitted


def _model_curve(test: str, data: pd.DataFrame, fit: pd.Series, held_strain: float):
    """``(x, model)`` of one fitted curve: strain or time, and the fitted stress (kPa)."""
    if test == "compression":
        return data["strain"], neo_hookean_engineering_stress_kpa(data["strain"], fit["c10_kpa"])
    model = held_strain * prony_modulus_kpa(
        data["time_s"],
        fit["e_inf_kpa"],
        fit["e1_kpa"],
        fit["e2_kpa"],
        min_to_s(fit["tau1_min"]),
        min_to_s(fit["tau2_min"]),
    )
    return data["time_s"], model


def material_curves(
    materials: pd.DataFrame,
    base_dir: str | Path,
    table1: pd.DataFrame,
    table2: pd.DataFrame,
    *,
    held_strain: float,
) -> list[dict[str, object]]:
    """The measured and fitted curves of every successful fit, for the materials figure.

    Returns one dict per curve: ``gel``, ``specimen``, ``test``, ``x`` (strain or
    ``time_s``), ``y`` (measured ``stress_kpa``) and ``model`` (fitted stress, kPa).
    """
    curves = []
    for rec in materials.itertuples(index=False):
        table = table1 if rec.test == "compression" else table2
        fit = table[
            (table["gel"] == rec.gel) & (table["specimen"].astype(str) == str(rec.specimen))
        ]
        if fit.empty or not fit["ok"].iloc[0]:
            continue
        data = pd.read_csv(Path(base_dir) / rec.path)
        x, model = _model_curve(rec.test, data, fit.iloc[0], held_strain)
        curves.append(
            {
                "gel": rec.gel,
                "specimen": rec.specimen,
                "test": rec.test,
                "x": x,
                "y": data["stress_kpa"],
                "model": model,
            }
        )
    return curves
