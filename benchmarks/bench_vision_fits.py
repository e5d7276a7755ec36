"""Ellipse and circle fits: the project's direct fit against OpenCV and scikit-image.

Run by hand::

    python benchmarks/bench_vision_fits.py [--reps 300]

Points as the segmenter produces them: n = 96 or 128 rays on an ellipse (semi-axes from
R_eff 15-150 px, AR 1.0-1.5, random angle), Gaussian radial noise 0.05-0.3 px, optionally
only an arc visible (100 %, 50 %, 30 %: two opposite arcs, the laser-bubble case).
Methods:
- ``halir_flusser_numpy``: the numpy direct fit the segmenter used before (kept here);
- ``segment_fit_ellipse_direct``: :func:`cavrheo.segment.fit_ellipse_direct` now
  (``cv2.fitEllipseDirect`` on centred points, conic and residual added);
- ``cv2_direct``: ``cv2.fitEllipseDirect`` (same Fitzgibbon criterion, C++);
- ``cv2_ams``: ``cv2.fitEllipseAMS``;
- ``skimage``: ``skimage.measure.EllipseModel`` (total least squares on the conic);
- circles: Kasa + Gauss-Newton (numpy, first version) against
  ``skimage.measure.CircleModel`` and :func:`cavrheo.segment.fit_circle` (CircleModel +
  covariance).

Writes results/benchmarks/vision_fits.csv (per method and visible fraction: median
microseconds per fit, median / p95 |relative R_eff error| of the fitted shape, median |AR
error|).
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np
import pandas as pd
from bench_vision_scenes import OUT
from skimage.measure import CircleModel, EllipseModel

from cavrheo import segment


def _r_eff(a, b):
    area, perim = segment.ellipse_area_perimeter_px(a, b)
    return 2 * area / perim


def _cv2(fn, pts):
    (cx, cy), (w, h), _ = fn(pts.astype(np.float32))
    return max(w, h) / 2, min(w, h) / 2


def _sk_ellipse(pts):
    model = EllipseModel.from_estimate(pts)
    if not model:
        return math.nan, math.nan
    a, b = model.axis_lengths
    return max(a, b), min(a, b)


def _ellipse_from_conic(conic: tuple, points_xy: np.ndarray) -> segment.EllipseFit | None:
    a, b, c, d, e, f = (float(v) for v in conic)
    den = b * b - 4 * a * c
    if den >= 0:
        return None
    cx = (2 * c * d - b * e) / den
    cy = (2 * a * e - b * d) / den
    # Value of the conic at the centre; the semi-axes follow from the quadratic form.
    f0 = a * cx * cx + b * cx * cy + c * cy * cy + d * cx + e * cy + f
    quad = np.array([[a, b / 2], [b / 2, c]])
    evals, evecs = np.linalg.eigh(quad)
    if f0 == 0 or np.any(-f0 / evals <= 0):
        return None
    semi = np.sqrt(-f0 / evals)
    i_major = int(np.argmax(semi))
    vx, vy = evecs[:, i_major]
    angle = (math.degrees(math.atan2(vy, vx)) + 90.0) % 180.0 - 90.0
    residual = segment.sampson_distance(conic, points_xy)
    return segment.EllipseFit(
        cx_px=cx,
        cy_px=cy,
        a_px=float(semi[i_major]),
        b_px=float(semi[1 - i_major]),
        angle_deg=angle,
        residual_px=float(np.sqrt(np.mean(residual**2))),
        n_points=len(points_xy),
        conic=(a, b, c, d, e, f),
    )


def halir_flusser_numpy(points_xy: np.ndarray) -> segment.EllipseFit | None:
    """The numpy Halir-Flusser direct fit the segmenter used before cv2.fitEllipseDirect.

    Parameters
    ----------
    points_xy : (N, 2) float array
        Boundary points (x, y), px; N >= 6.

    Returns
    -------
    EllipseFit or None
        None when the points do not determine an ellipse.
    """
    points_xy = np.asarray(points_xy, dtype=np.float64)
    if points_xy.ndim != 2 or points_xy.shape[1] != 2:
        raise ValueError(f"points_xy must have shape (N, 2), got {points_xy.shape}")
    if len(points_xy) < 6:
        return None
    # Centre and scale the points first: the scatter matrix is badly conditioned otherwise.
    mean = points_xy.mean(axis=0)
    scale = float(np.sqrt(((points_xy - mean) ** 2).sum(axis=1).mean())) or 1.0
    x = (points_xy[:, 0] - mean[0]) / scale
    y = (points_xy[:, 1] - mean[1]) / scale
    d1 = np.column_stack([x * x, x * y, y * y])
    d2 = np.column_stack([x, y, np.ones_like(x)])
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        return None
    m = s1 + s2 @ t
    m = np.array([m[2] / 2, -m[1], m[0] / 2])
    evals, evecs = np.linalg.eig(m)
    evecs = np.real(evecs)
    cond = 4 * evecs[0] * evecs[2] - evecs[1] ** 2
    good = np.nonzero(cond > 0)[0]
    if len(good) == 0:
        return None
    a1 = evecs[:, good[0]]
    a2 = t @ a1
    # Back to pixel coordinates: substitute x_n = (x - mx)/s, y_n = (y - my)/s.
    ca, cb, cc = a1 / np.array([scale**2, scale**2, scale**2])
    cd, ce, cf = a2[0] / scale, a2[1] / scale, a2[2]
    mx, my = mean
    conic = (
        ca,
        cb,
        cc,
        cd - 2 * ca * mx - cb * my,
        ce - 2 * cc * my - cb * mx,
        ca * mx**2 + cb * mx * my + cc * my**2 - cd * mx - ce * my + cf,
    )
    return _ellipse_from_conic(conic, points_xy)


def _hf(pts):
    fit = halir_flusser_numpy(pts)
    return (fit.a_px, fit.b_px) if fit is not None else (math.nan, math.nan)


def _production(pts):
    fit = segment.fit_ellipse_direct(pts)
    return (fit.a_px, fit.b_px) if fit is not None else (math.nan, math.nan)


def _circle_gn(pts):
    """Kasa start + Gauss-Newton on the distances (the first version of fit_circle)."""
    x, y = pts[:, 0], pts[:, 1]
    sol, *_ = np.linalg.lstsq(np.column_stack([x, y, np.ones_like(x)]), x * x + y * y, rcond=None)
    p = np.array([sol[0] / 2, sol[1] / 2, 0.0])
    p[2] = math.sqrt(max(sol[2] + p[0] ** 2 + p[1] ** 2, 1e-12))
    for _ in range(10):
        dx, dy = x - p[0], y - p[1]
        d = np.maximum(np.hypot(dx, dy), 1e-12)
        jac = np.column_stack([-dx / d, -dy / d, -np.ones_like(d)])
        delta, *_ = np.linalg.lstsq(jac, -(d - p[2]), rcond=None)
        p += delta
        if np.abs(delta).max() < 1e-6:
            break
    return p[2], p[2]


def _circle_ours(pts):
    out = segment.fit_circle(pts)
    return (out[0][2],) * 2 if out is not None else (math.nan, math.nan)


def _circle_sk(pts):
    model = CircleModel.from_estimate(pts)
    return (model.radius,) * 2 if model else (math.nan, math.nan)


ELLIPSE_METHODS = {
    "halir_flusser_numpy": _hf,
    "cv2_direct": lambda p: _cv2(cv2.fitEllipseDirect, p),
    "segment_fit_ellipse_direct": _production,
    "cv2_ams": lambda p: _cv2(cv2.fitEllipseAMS, p),
    "skimage_ellipse": _sk_ellipse,
}
CIRCLE_METHODS = {
    "circle_gauss_newton": _circle_gn,
    "skimage_circle": _circle_sk,
    "segment_fit_circle": _circle_ours,
}


def _points(rng, visible, circle):
    r_eff = rng.uniform(15, 150)
    ar = 1.0 if circle else rng.uniform(1.0, 1.5)
    b = r_eff * 2 * float(__import__("scipy.special", fromlist=["ellipe"]).ellipe(1 - 1 / ar**2))
    b /= math.pi
    a = ar * b
    n = 128 if r_eff > 20 else 96
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ang = rng.uniform(0, np.pi)
    if visible < 1:  # two opposite arcs about the horizontal (frame height too small)
        half = visible * np.pi / 2
        keep = (np.abs(np.angle(np.exp(1j * t))) < half) | (
            np.abs(np.angle(-np.exp(1j * t))) < half
        )
        t = t[keep]
        ang = rng.uniform(-0.2, 0.2)
    sigma = rng.uniform(0.05, 0.3)
    psi = t - ang
    r = a * b / np.sqrt((b * np.cos(psi)) ** 2 + (a * np.sin(psi)) ** 2) + rng.normal(
        0, sigma, len(t)
    )
    pts = np.column_stack([300 + r * np.cos(t), 200 + r * np.sin(t)])
    return pts, _r_eff(a, b), a / b


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=300)
    args = parser.parse_args()
    rows = []
    for visible in (1.0, 0.5, 0.3):
        for circle, methods in ((False, ELLIPSE_METHODS), (True, CIRCLE_METHODS)):
            rng = np.random.default_rng(int(visible * 10) + 100 * circle)
            cases = [_points(rng, visible, circle) for _ in range(args.reps)]
            for name, fn in methods.items():
                times, err, dar = [], [], []
                for pts, r_true, ar_true in cases:
                    t0 = time.perf_counter()
                    a, b = fn(pts)
                    times.append(time.perf_counter() - t0)
                    err.append(abs(_r_eff(a, b) / r_true - 1) if np.isfinite(a) else math.nan)
                    dar.append(abs(a / b - ar_true) if np.isfinite(a) else math.nan)
                err, dar = np.array(err), np.array(dar)
                rows.append(dict(
                    method=name, shape="circle" if circle else "ellipse", visible=visible,
                    us_per_fit=1e6 * float(np.median(times)),
                    failed=float(np.isnan(err).mean()),
                    r_eff_median_pct=100 * float(np.nanmedian(err)),
                    r_eff_p95_pct=100 * float(np.nanpercentile(err, 95)),
                    ar_median=float(np.nanmedian(dar)),
                ))  # fmt: skip
                print(rows[-1], flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(OUT / "vision_fits.csv", index=False)


if __name__ == "__main__":
    main()
