"""Rolling-shutter readout: estimated from the movie, then removed from the outlines.

A phone's CMOS sensor reads its rows one after the other: at 240 fps the readout takes a
large part of the 4.2 ms frame interval. Row ``k`` of an ``L``-row frame is read at
``T (k - (L - 1) / 2) / L`` frame intervals after the frame time (the time of the middle
row), ``T`` the readout time in frame intervals. A bubble that grows or moves during the
readout is imaged as a mixture of times, and the segmenter measures that imaged shape
faithfully. With the boundary moving at the velocity field ``v(p)``, a point imaged at
``p'`` was, at the frame time, at ``p = p' - T tau(p') v(p')`` (first order in ``T``;
``tau`` the row's readout offset per unit ``T``). This module:

1. **Estimates T from the movie** (:func:`estimate_readout`). Each growth frame's outline
   points give an ellipse (centre ``c``, shape matrix ``S = L L^T``); the series give the
   rates ``c'`` and ``S'`` (local quadratic fits over +-2 frames), hence the affine
   velocity field ``v(p) = c' + G (p - c)`` with ``G`` symmetric, ``G S + S G = S'``
   (a circle: ``G = (R'/R) I``). To first order a growing circle of radius R is imaged as
   a circle shifted along the readout by ``T R' R / L`` (the rows of its far side are
   read later, when it is bigger); a moving one is sheared, which changes its AR and area.
   T is the readout for which the outlines mapped to the frame time (step 2) have centres
   on the path of a bubble growing self-similarly from a fixed point such as a needle
   tip, ``c = c_0 + K s`` on both axes (``s = sqrt(a b)``, the equivalent-area radius):
   Gauss-Newton steps on T, the derivatives of the corrected centres and sizes with T
   taken numerically, each a weighted least-squares fit of ``c_0, K`` and the step. Its
   standard error is the least-squares one, inflated by the residuals' lag-1
   autocorrelation (``sqrt((1 + rho) / (1 - rho))``: consecutive centres share their
   errors). When that path does not explain the centres (``|T| > 2`` or T outside
   ``[-3 sd, 1 + 3 sd]``), a constant drift ``c_1 t`` is added to it (a bubble carried
   along as it grows). T is **distinguishable from zero** when
   ``T >= min_significance x sd``, and plausible when ``T <= 1 + 3 sd`` (a readout cannot
   outlast the frame interval; a larger or a significantly negative value is centre
   motion the model does not explain: not applied). The onset frame is left out of the estimate and the
   correction (its first rows were read before the bubble was there).
2. **Corrects** (:func:`correct_frames`): each outline point is moved to the frame time,
   ``p = p' - T tau(p') v(p')``, with ``v`` from the corrected series (three passes); an
   ellipse is fitted to the raw and to the corrected points of each frame, and the frames
   table moves by the difference: centroid + the centre shift; area, perimeter, R_eff,
   axes by the ratios of the two fits; AR by their AR ratio, angle by their angle
   difference. The segmenter's own refinements (edge-blur and profile corrections,
   clipped-arc models, roughness) stay in the values; only the readout's first-order
   change is removed. A global-shutter movie estimates ~0, is not corrected, and its
   frames table stays byte-for-byte the segmenter's.

The readout axis: sensor rows top to bottom of the stored image, turned with the
movie's display rotation (``cavrheo.video`` rotates frames counter-clockwise by
``rotation_deg``): 0 -> rows top to bottom, 90 -> columns left to right, 180 -> rows
bottom to top, 270 -> columns right to left. The signed estimate is recorded.

Config (``segment:``): ``rolling_shutter_readout_ms`` (``auto``: estimate and correct when
distinguishable from zero; a number >= 0: the camera's known readout, applied as given;
0: a global shutter, never corrected) and ``rolling_shutter_min_significance``; the
sample sheet's ``readout_ms`` replaces the first for one sample. Measured in
``benchmarks/bench_vision_shutter.py`` (docs/notes/vision.md, sixth session).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

DEFAULT_MIN_SIGNIFICANCE = 4.0
RATE_HALF_WINDOW = 2  # frames either side in the local quadratic fits of the rates
MIN_POINTS = 12  # fewest outline points of a frame that is used
MIN_FRAMES = 8  # fewest growth frames for an estimate
N_PASSES = 3  # correction passes (rates from the corrected series)
MAX_ITER = 6  # Gauss-Newton steps of the estimate
STEP_FRAMES = 0.05  # readout step of the numerical derivative, frame intervals


@dataclass(frozen=True)
class ShutterSetting:
    """``readout_ms`` None: estimate from the movie (``auto``); else the given readout."""

    readout_ms: float | None = None
    min_significance: float = DEFAULT_MIN_SIGNIFICANCE


def split_options(options: Mapping | None, overrides: Mapping) -> tuple[dict, dict, ShutterSetting]:
    """The segmenter's options and per-sample overrides without this module's keys, and
    the shutter setting: the config's ``rolling_shutter_readout_ms``, replaced by the
    sample sheet's ``readout_ms`` where that cell is filled."""
    opts, over = dict(options or {}), dict(overrides or {})
    raw = opts.pop("rolling_shutter_readout_ms", "auto")
    sig = float(opts.pop("rolling_shutter_min_significance", DEFAULT_MIN_SIGNIFICANCE))
    if "readout_ms" in over:
        raw = over.pop("readout_ms")
    return opts, over, ShutterSetting(parse_readout_ms(raw), sig)


def parse_readout_ms(value) -> float | None:
    """``auto`` (or empty) -> None; a number >= 0 (ms) -> float; else ValueError."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "auto")):
        return None
    try:
        ms = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"rolling_shutter_readout_ms must be 'auto' or ms >= 0, got {value!r}"
        ) from None
    if not (math.isfinite(ms) and ms >= 0):
        raise ValueError(f"rolling_shutter_readout_ms must be 'auto' or ms >= 0, got {value!r}")
    return ms


@dataclass(frozen=True)
class ReadoutAxis:
    """Readout coordinate of an image point: ``sign * p[index]`` over ``length`` px."""

    index: int  # 0: x (columns), 1: y (rows)
    sign: float
    length: int
    name: str

    def tau(self, xy: np.ndarray) -> np.ndarray:
        """Readout offset from the middle row per unit readout time (frames / frames)."""
        return self.sign * (xy[..., self.index] - (self.length - 1) / 2.0) / self.length


def readout_axis(width_px: int, height_px: int, rotation_deg: int = 0) -> ReadoutAxis:
    """The sensor's row order in the displayed (rotated) frames (module docstring)."""
    k = (int(rotation_deg) // 90) % 4
    return [
        ReadoutAxis(1, 1.0, int(height_px), "rows top to bottom"),
        ReadoutAxis(0, 1.0, int(width_px), "columns left to right"),
        ReadoutAxis(1, -1.0, int(height_px), "rows bottom to top"),
        ReadoutAxis(0, -1.0, int(width_px), "columns right to left"),
    ][k]


# --------------------------------------------------------------------------- shapes
def _shape(points: np.ndarray):
    """(centre (2,), S (2, 2)) of the ellipse fitted to the points, or None."""
    from cavrheo.segment import fit_ellipse_direct

    fit = fit_ellipse_direct(points)
    if fit is None:
        return None
    th = math.radians(fit.angle_deg)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    s = rot @ np.diag([fit.a_px**2, fit.b_px**2]) @ rot.T
    return np.array([fit.cx_px, fit.cy_px]), s, fit


def _rates(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """d values / dt (per frame) by local quadratic fits over +-RATE_HALF_WINDOW frames
    (a line with 2 frames); NaN where a frame has no neighbour."""
    out = np.full(values.shape, np.nan)
    for i, ti in enumerate(t):
        near = np.abs(t - ti) <= RATE_HALF_WINDOW
        n = int(near.sum())
        if n < 2:
            continue
        dt = t[near] - ti
        deg = 2 if n >= 3 else 1
        basis = np.vander(dt, deg + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(basis, values[near], rcond=None)
        out[i] = coef[1]
    return out


def _velocity_fields(t, centres, shapes):
    """(c', G) per frame: centre rate (px/frame) and the symmetric rate matrix G with
    G S + S G = S' (three linear equations in g11, g12, g22)."""
    flat = np.stack([shapes[:, 0, 0], shapes[:, 0, 1], shapes[:, 1, 1]], axis=1)
    dc = _rates(t, centres)
    ds = _rates(t, flat)
    s11, s12, s22 = flat.T
    zero = np.zeros_like(s11)
    m = np.stack([np.stack([2 * s11, 2 * s12, zero], -1),
                  np.stack([s12, s11 + s22, s12], -1),
                  np.stack([zero, 2 * s12, 2 * s22], -1)], axis=1)  # fmt: skip
    g = np.full(shapes.shape, np.nan)
    ok = np.all(np.isfinite(ds), axis=1)
    if ok.any():
        sol = np.linalg.solve(m[ok], ds[ok][..., None])[..., 0]
        g[ok] = np.stack([np.stack([sol[:, 0], sol[:, 1]], -1),
                          np.stack([sol[:, 1], sol[:, 2]], -1)], axis=1)  # fmt: skip
    return dc, g


def _displace(points, centre, dc, g, weight):
    """points + weight (per point) x v(points), v = dc + g (p - centre)."""
    v = dc[None, :] + (points - centre[None, :]) @ g.T
    return points + weight[:, None] * v


# --------------------------------------------------------------------------- estimate
@dataclass(frozen=True)
class ReadoutEstimate:
    """Readout time estimated from a movie (frames: fractions of the frame interval)."""

    readout_frames: float
    sd_frames: float
    significance: float
    n_frames: int
    detected: bool
    plausible: bool
    reason: str


def _growth_shapes(
    outlines: Mapping[int, np.ndarray],
    frames: list[int],
    times: Mapping[int, float] | None = None,
):
    """Rows (frame, points, centre, shape, fit, t) of the frames with an outline; ``t`` the
    frame's capture time in frame intervals (``times``; the decoded index without it, or
    where a frame has none: a movie without dropped frames)."""
    rows = []
    for f in frames:
        pts = outlines.get(f)
        if pts is None or len(pts) < MIN_POINTS:
            continue
        got = _shape(np.asarray(pts, dtype=np.float64))
        if got is not None and np.all(np.isfinite(got[1])):
            t = float(times.get(f, f)) if times is not None else float(f)
            rows.append((f, np.asarray(pts, dtype=np.float64), got[0], got[1], got[2], t))
    return rows


def capture_times(table: pd.DataFrame, fps: float) -> dict[int, float]:
    """frame -> capture time in frame intervals (``time_s`` x fps) of a frames table: the
    slots of the capture grid, so the rates stay right across dropped frames."""
    if "time_s" not in table.columns or not (fps > 0):
        return {}
    t = pd.to_numeric(table["time_s"], errors="coerce").to_numpy(dtype=float) * fps
    f = table["frame"].to_numpy()
    t = np.where(np.abs(t - np.round(t)) < 1e-6, np.round(t), t)  # slots are whole numbers
    return {int(a): float(b) for a, b in zip(f, t, strict=True) if np.isfinite(b)}


def estimate_readout(
    outlines: Mapping[int, np.ndarray],
    frames: list[int],
    axis: ReadoutAxis,
    min_significance: float = DEFAULT_MIN_SIGNIFICANCE,
    times: Mapping[int, float] | None = None,
) -> ReadoutEstimate:
    """Readout time from the apparent centre shifts of the growth frames (module doc, 1).

    Parameters
    ----------
    outlines : mapping frame -> (N, 2) float array
        Sub-pixel outline points (x, y; full-frame px) of the frames.
    frames : list of int
        The growth frames to use (measured, onset to collapse).
    axis : ReadoutAxis
    min_significance : float
        ``|T| / sd`` from which T is distinguishable from zero.
    times : mapping frame -> capture time in frame intervals, optional
        (:func:`capture_times`); the decoded index without it.
    """
    rows = _growth_shapes(outlines, frames, times)
    n = len(rows)
    if n < MIN_FRAMES:
        return ReadoutEstimate(math.nan, math.nan, math.nan, n, False, False,
                               f"too few growth frames with an outline ({n} < {MIN_FRAMES})")  # fmt: skip
    t_hat, sd = _gauss_newton(rows, axis, drift=False)
    path = "self-similar"
    if not (abs(t_hat) <= 2.0 and -3.0 * sd <= t_hat <= 1.0 + 3.0 * sd):
        # the plain path does not explain the centres: allow a constant drift as well
        t_hat, sd = _gauss_newton(rows, axis, drift=True)
        path = "self-similar + drift"
    if not (np.isfinite(sd) and sd > 0 and np.isfinite(t_hat)):
        return ReadoutEstimate(t_hat, sd, math.nan, n, False, False,
                               "the growth does not separate a readout from the centre path")  # fmt: skip
    z = abs(t_hat) / sd
    detected = z >= min_significance
    plausible = -3.0 * sd <= t_hat <= 1.0 + 3.0 * sd
    if not detected:
        reason = f"readout {t_hat:.3f} +- {sd:.3f} frame not distinguishable from zero"
    elif t_hat < 0:
        reason = (f"readout {t_hat:.3f} +- {sd:.3f} frame is negative (against the sensor's "
                  "row order): centre motion a readout does not explain")  # fmt: skip
    elif not plausible:
        reason = (f"readout {t_hat:.3f} +- {sd:.3f} frame exceeds the frame interval: "
                  "centre motion a readout does not explain (a drifting bubble?)")  # fmt: skip
    else:
        reason = f"readout {t_hat:.3f} +- {sd:.3f} frame ({z:.1f} sd)"
    reason += f"; centre path {path}"
    return ReadoutEstimate(float(t_hat), float(sd), float(z), n, bool(detected),
                           bool(plausible), reason)  # fmt: skip


def _gauss_newton(rows: list, axis: ReadoutAxis, drift: bool) -> tuple[float, float]:
    """(T, sd): Gauss-Newton steps on T (module doc, 1); ``drift`` adds c_1 t to the path."""
    t = np.array([r[5] for r in rows], dtype=float)
    t_hat, sd, k_prev = 0.0, math.nan, None
    for _ in range(MAX_ITER):
        c0, s0, _ = _corrected_series(rows, axis, t_hat)
        c1, s1, _ = _corrected_series(rows, axis, t_hat + STEP_FRAMES)
        size0, size1 = _size(s0), _size(s1)
        dc = (c1 - c0) / STEP_FRAMES
        dsize = (size1 - size0) / STEP_FRAMES
        step, sd, k_prev = _regress(c0, size0, dsize, dc, k_prev, t if drift else None)
        if not np.isfinite(step):
            break
        t_hat += step
        if abs(step) < 1e-3 or abs(t_hat) > 5.0:  # converged, or far outside any readout
            break
    return float(t_hat), float(sd)


def _size(shapes: np.ndarray) -> np.ndarray:
    """Equivalent-area radius sqrt(a b) of shape matrices (n, 2, 2)."""
    return np.sqrt(np.sqrt(np.clip(np.linalg.det(shapes), 0, None)))


def _regress(centres, size, dsize, dc, k_prev, t=None):
    """One Gauss-Newton step: (dT, sd of T, K) from centres = c0 + K size + dT (K dsize -
    dc) on both axes (weights from each axis' residual scatter; the sd inflated by the
    residuals' lag-1 autocorrelation). ``k_prev`` None: K from a first fit with dT = 0."""
    n = len(size)
    one, zero = np.ones(n), np.zeros(n)
    y = np.concatenate([centres[:, 0], centres[:, 1]])
    nuisance = np.vstack([np.column_stack([one, size, zero, zero]),
                          np.column_stack([zero, zero, one, size])])  # fmt: skip
    if t is not None:
        nuisance = np.column_stack([nuisance, np.concatenate([t, zero]), np.concatenate([zero, t])])
    if k_prev is None:
        coef, *_ = np.linalg.lstsq(nuisance, y, rcond=None)
        k_prev = (coef[1], coef[3])
    xt = np.concatenate([k_prev[0] * dsize - dc[:, 0], k_prev[1] * dsize - dc[:, 1]])
    x = np.column_stack([nuisance, xt])
    w = np.ones(2 * n)
    for _ in range(2):  # OLS, then weights from each axis' residual scatter
        coef, *_ = np.linalg.lstsq(x * w[:, None], y * w, rcond=None)
        res = y - x @ coef
        sx = max(float(np.sqrt(np.mean(res[:n] ** 2))), 1e-6)
        sy = max(float(np.sqrt(np.mean(res[n:] ** 2))), 1e-6)
        w = np.concatenate([np.full(n, 1 / sx), np.full(n, 1 / sy)])
    xw = x * w[:, None]
    dof = max(2 * n - x.shape[1], 1)
    sigma2 = float(np.sum((res * w) ** 2)) / dof
    try:
        cov = np.linalg.inv(xw.T @ xw) * sigma2
    except np.linalg.LinAlgError:
        return float(coef[-1]), math.nan, (coef[1], coef[3])
    rho = []
    for part in (res[:n] * w[:n], res[n:] * w[n:]):
        den = float(np.dot(part, part))
        rho.append(float(np.dot(part[1:], part[:-1])) / den if den > 0 else 0.0)
    r = min(max(float(np.mean(rho)), 0.0), 0.9)
    sd = float(math.sqrt(max(cov[-1, -1], 0.0)) * math.sqrt((1 + r) / (1 - r)))
    return float(coef[-1]), sd, (coef[1], coef[3])


# --------------------------------------------------------------------------- correction
def _corrected_series(rows: list, axis: ReadoutAxis, readout_frames: float):
    """(centres, shapes, fits) of the outline points mapped to the frame time; ``fits``:
    frame -> (raw fit, corrected fit), for the frames that could be corrected."""
    t = np.array([r[5] for r in rows], dtype=float)
    centres = np.array([r[2] for r in rows])
    shapes = np.array([r[3] for r in rows])
    fits: dict[int, tuple] = {}
    for _ in range(N_PASSES):
        dc, g = _velocity_fields(t, centres, shapes)
        new_c, new_s = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
        for i, (f, pts, *_) in enumerate(rows):
            if not (np.all(np.isfinite(dc[i])) and np.all(np.isfinite(g[i]))):
                continue
            w = -readout_frames * axis.tau(pts)
            got = _shape(_displace(pts, centres[i], dc[i], g[i], w))
            if got is not None:
                new_c[i], new_s[i] = got[0], got[1]
                fits[f] = (rows[i][4], got[2])
        centres, shapes = new_c, new_s
    return centres, shapes, fits


def corrected_shapes(outlines: Mapping[int, np.ndarray], frames: list[int], axis: ReadoutAxis,
                     readout_frames: float,
                     times: Mapping[int, float] | None = None) -> dict[int, tuple]:  # fmt: skip
    """Per frame: (raw fit, corrected fit) (:class:`cavrheo.segment.EllipseFit`) of the
    outline points mapped to the frame time (module doc, 2); ``times`` as in
    :func:`estimate_readout`."""
    rows = _growth_shapes(outlines, frames, times)
    if len(rows) < 2:
        return {}
    return _corrected_series(rows, axis, readout_frames)[2]


def correct_frames(
    table: pd.DataFrame, fits: Mapping[int, tuple], mm_per_px: float
) -> pd.DataFrame:
    """The frames table with each corrected frame moved by its fits' difference."""
    from cavrheo.segment import ellipse_area_perimeter_px

    out = table.copy()
    index = {int(f): k for k, f in enumerate(out["frame"].to_numpy())}
    cols = {c: out.columns.get_loc(c) for c in out.columns}
    vals = out.to_numpy(dtype=object)

    def scale(k, col, factor):
        v = vals[k, cols[col]]
        if v is not None and np.isfinite(float(v)):
            vals[k, cols[col]] = float(v) * factor

    for f, (a, b) in fits.items():
        k = index.get(int(f))
        if k is None:
            continue
        area0, per0 = ellipse_area_perimeter_px(a.a_px, a.b_px)
        area1, per1 = ellipse_area_perimeter_px(b.a_px, b.b_px)
        for col, d in (("centroid_x_mm", b.cx_px - a.cx_px), ("centroid_y_mm", b.cy_px - a.cy_px)):
            v = vals[k, cols[col]]
            if v is not None and np.isfinite(float(v)):
                vals[k, cols[col]] = float(v) + d * mm_per_px
        scale(k, "area_mm2", area1 / area0)
        scale(k, "perimeter_mm", per1 / per0)
        scale(k, "r_eff_mm", (area1 / area0) / (per1 / per0))
        scale(k, "major_mm", b.a_px / a.a_px)
        scale(k, "minor_mm", b.b_px / a.b_px)
        scale(k, "ar", (b.a_px / b.b_px) / (a.a_px / a.b_px))
        v = vals[k, cols["angle_deg"]]
        if v is not None and np.isfinite(float(v)):
            d = (b.angle_deg - a.angle_deg + 90.0) % 180.0 - 90.0
            vals[k, cols["angle_deg"]] = (float(v) + d + 90.0) % 180.0 - 90.0
    return pd.DataFrame(vals, columns=out.columns).astype(out.dtypes.to_dict())


# --------------------------------------------------------------------------- the sample
def growth_frames(table: pd.DataFrame, onset: int | None, collapse: int | None) -> list[int]:
    """Frames from the onset to before the collapse with a measured R_eff."""
    if onset is None:
        return []
    f = table["frame"].to_numpy()
    keep = (f >= onset) & np.isfinite(table["r_eff_mm"].to_numpy(dtype=float))
    if collapse is not None:
        keep &= f < collapse
    return [int(v) for v in f[keep]]


def correct_sample(
    frames_csv: str | Path,
    outlines_npz: str | Path,
    *,
    fps: float,
    um_per_px: float,
    width_px: int,
    height_px: int,
    rotation_deg: int,
    onset_frame: int | None,
    collapse_frame: int | None,
    setting: ShutterSetting,
) -> dict:
    """Estimate the readout of one segmented sample and correct its frames table in place
    (atomically; untouched unless a correction is applied). Returns the side-file record:
    ``setting`` (``auto`` or the given ms), ``axis``, ``readout_ms_estimate``,
    ``readout_sd_ms``, ``readout_frames_estimate``, ``readout_sd_frames``,
    ``significance``, ``n_frames_used``, ``applied`` (bool), ``readout_ms_applied``,
    ``n_frames_corrected`` and ``reason``."""
    from cavrheo.io import write_csv
    from cavrheo.qc_movie import read_outlines

    axis = readout_axis(width_px, height_px, rotation_deg)
    ms_per_frame = 1000.0 / fps
    rec = {"setting": "auto" if setting.readout_ms is None else setting.readout_ms,
           "axis": axis.name, "min_significance": setting.min_significance,
           "readout_ms_estimate": math.nan, "readout_sd_ms": math.nan,
           "readout_frames_estimate": math.nan, "readout_sd_frames": math.nan,
           "significance": math.nan, "n_frames_used": 0, "applied": False,
           "readout_ms_applied": 0.0, "n_frames_corrected": 0, "reason": ""}  # fmt: skip
    try:
        table = pd.read_csv(frames_csv)
        outlines = read_outlines(outlines_npz)
        frames = growth_frames(table, onset_frame, collapse_frame)
        # the onset frame's first rows were read before (or as) the bubble appeared: its
        # shape follows no growth law, so the estimate and the correction (and their rates)
        # start one frame later; the onset frame keeps its imaged shape
        frames = frames[1:]
        times = capture_times(table, fps)  # slots: rates across dropped frames
        est = estimate_readout(outlines, frames, axis, setting.min_significance, times)
        rec.update(readout_frames_estimate=est.readout_frames, readout_sd_frames=est.sd_frames,
                   readout_ms_estimate=est.readout_frames * ms_per_frame,
                   readout_sd_ms=est.sd_frames * ms_per_frame, significance=est.significance,
                   n_frames_used=est.n_frames, reason=est.reason)  # fmt: skip
        if setting.readout_ms is None:
            if not (est.detected and est.plausible):
                return rec
            readout = est.readout_frames
        else:
            readout = setting.readout_ms / ms_per_frame
            rec["reason"] = f"readout {setting.readout_ms:g} ms given; estimate: {est.reason}"
            if readout == 0:
                return rec
        fits = corrected_shapes(outlines, frames, axis, readout, times)
        if not fits:
            rec["reason"] += "; too few frames to correct"
            return rec
        mm_per_px = um_per_px / 1000.0
        write_csv(frames_csv, correct_frames(table, fits, mm_per_px))
        rec.update(applied=True, readout_ms_applied=readout * ms_per_frame,
                   n_frames_corrected=len(fits))  # fmt: skip
        return rec
    except (ValueError, KeyError, OSError, np.linalg.LinAlgError) as err:
        rec.update(applied=False, readout_ms_applied=0.0, n_frames_corrected=0)
        rec["reason"] = (
            f"rolling shutter not estimated ({type(err).__name__}: {err}); frames as segmented"
        )
        return rec
