"""Bubble outlines from transmitted-light movies: background, onset, sub-pixel edge, ellipse.

The scene (``cavrheo.synth.scene``; docs/physics.md section 2): an air bubble in a gel is a
diverging lens, seen from above as a thick dark rim around a brighter centre, pierced by
the dark needle bar whose tip sits in the bubble; the illumination has vignetting and a
slow drift; large bubbles leave the field of view.

Method (production; ``method`` column ``rays-cheap`` / ``rays-robust``)
-----------------------------------------------------------------------
1. Background model: the mean of the pre-roll frames, accumulated while the onset
   detector sees nothing, frozen after ``n_background`` frames or at the onset. The
   needle is where the background is darker than ``1 - needle_contrast`` times its own
   grey-level closing (a flat-illumination estimate), dilated by ``needle_margin_px``.
2. Ratio ``frame / background`` (removes vignetting and the needle's own darkness),
   divided by a scalar gain, the median ratio at the outer end of the rays (removes the
   illumination drift). It is evaluated only at the ray samples, never on whole frames.
3. Onset and re-acquisition: on a decimated ratio image (:func:`onset_step`: 4x at
   640x360, 12x at 1920x1080), the largest connected region darker than
   ``1 - onset_contrast`` after a 3x3 mean gives a centre and a size.
4. Edge: rays from the current centre estimate (``clip(2 pi r / 1.5 px, 64, 128)`` of
   them); the ratio is sampled bilinearly every ``sample_step_px`` (1 px) in a band
   around the predicted outline; the edge point of a ray is the outermost upward
   crossing of the half level between rim and background, linearly interpolated: one
   sub-pixel point per ray. Searching from the outside in makes the bright centre
   irrelevant (it is "filled" by construction). The rim level is re-measured on each
   frame ``clip(0.15 r, 2, 4)`` px inside the first-pass edge and the background 4 px
   outside it (medians over the rays off the needle), and the crossings are recomputed
   at the new half level. In the scene model that level lies exactly on the true
   outline (``cavrheo.synth.scene``: ``I = B (1 + T_rim) / 2`` at distance 0); no curvature
   correction is applied (PSF curvature bias ``sigma^2 / 2R`` ~ 0.01 px at R = 20 px).
5. Points are left out of the fit when they fall on the needle mask, within 1.5 px of the
   frame border, at either end of the search band, or on a ray along which the bubble
   reaches the border (a clipped ray). A direct least-squares ellipse (Fitzgibbon, in the
   numerically stable form of Halir & Flusser) is fitted to the rest; points farther
   than ``max(3 x robust sigma, 0.5 px)`` (Sampson distance) are dropped and the fit
   repeated.
6. Measures. Unclipped outline: the polar curve r(theta) about the ellipse centre, gaps
   (needle, rejected rays) filled from the fitted ellipse, is smoothed by keeping its
   first ``n_harmonics`` (24, at most n_rays / 4) Fourier harmonics -- a polygon
   perimeter of a noisy contour is biased high -- and ``A = 1/2 int r^2 dtheta``,
   ``P = int sqrt(r^2 + r'^2) dtheta`` (exact on the series). Clipped outline (any
   clipped ray): A and P of the fitted ellipse (``pi a b`` and the exact
   elliptic-integral perimeter), flagged ``clipped=1``. ``R_eff = 2A/P`` (eq. 11);
   major/minor are the FULL axes 2a, 2b; AR = a/b; the angle is that of the major axis
   from +x towards +y (image axes, y down) in [-90, 90); the centroid is the ellipse
   centre.
7. Cheap path, robust path: a frame is first measured in a band (``max(4 px, 0.06 a,
   2 x last growth)``) around the previous frame's ellipse grown by the last growth
   step, with the previous frame's level and one level pass. Only if that result is not
   ok (coverage, residual, blur or size checks below) is the frame measured again on
   the robust path: re-acquisition by the blob detector, rays over the full radius from
   the blob centre, two level passes; the better of the two results is kept. On the
   demo scenes the robust path runs on ~3-16 % of the growth frames (the first frames,
   when growth per frame is largest) and halves the cost against running it on every
   frame, at equal accuracy (benchmarks/bench_vision_stability.py).
8. Quality: ``ok``; ``clipped`` (outline leaves the frame: A, P from the ellipse);
   ``unsure`` (an outline was found but fails a check -- fit residual > 0.35 px, edge on
   too few rays, edge blurred (25-75 % width > ``min(4 px, 0.1 b)``: motion blur of a
   fast onset), semi-minor axis < 9 px -- and its measures are left empty rather than
   wrong; also a tracked bubble seen only by the blob detector); ``no_bubble`` (before
   the onset); ``lost`` (after the onset, nothing found);
   ``collapsed`` (from the collapse on). ``detected`` is 1 for ok, clipped and unsure.
9. Onset: the first detected frame that starts a run of ``n_confirm`` detected frames
   (an unsure, motion-blurred first frame still marks the onset). Collapse: the first
   frame of the final run of at least ``n_confirm`` frames that are not ok/clipped --
   its first frame without any outline when it has one (a breaking-up outline is still
   a bubble), else its first frame. Frames after the collapse are not measured. The
   growth window is [onset, collapse).
10. A :class:`cavrheo.video.MovieError` raised by the frame iterable becomes
    ``ok=False`` with the error (file, frame reached) as the reason, never an exception.

Pixel coordinates: x = column, y = row, pixel centres at integers (as ``cavrheo.synth.scene``);
millimetres are pixels x ``um_per_px`` / 1000 from the same origin (the top-left pixel
centre). Time is frame index / ``fps`` (the capture rate, not the container's).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import cv2
import numpy as np
import pandas as pd
from scipy.special import ellipe

from cavrheo.contract import FRAME_COLUMNS
from cavrheo.video import MovieError

EXTRA_COLUMNS = ("clipped", "quality", "fit_residual_px", "method")
QUALITIES = ("ok", "clipped", "unsure", "no_bubble", "lost", "collapsed")


def onset_step(shape: tuple[int, ...]) -> int:
    """Subsampling of the onset / re-acquisition detector: ~90 samples across the short
    side (4 at 640x360, 12 at 1920x1080), so its cost does not grow with the frame."""
    return max(2, int(round(min(shape[:2]) / 90)))


_BORDER_PX = 1.5  # edge points closer than this to the frame border are not fitted


@dataclass(frozen=True)
class EllipseFit:
    """A fitted ellipse, px.

    Attributes
    ----------
    cx_px, cy_px : float
        Centre (x = column, y = row).
    a_px, b_px : float
        Semi-major and semi-minor axes, ``a_px >= b_px``.
    angle_deg : float
        Major axis from +x towards +y, in [-90, 90).
    residual_px : float
        RMS Sampson (first-order geometric) distance of the inlier points.
    n_points : int
        Inlier points used.
    conic : tuple of float
        ``(A, B, C, D, E, F)`` of ``A x^2 + B x y + C y^2 + D x + E y + F = 0``.
    """

    cx_px: float
    cy_px: float
    a_px: float
    b_px: float
    angle_deg: float
    residual_px: float
    n_points: int
    conic: tuple[float, float, float, float, float, float]

    def polar_radius(self, theta: np.ndarray) -> np.ndarray:
        """Distance from the centre to the ellipse along the directions ``theta`` (rad)."""
        psi = theta - math.radians(self.angle_deg)
        return (self.a_px * self.b_px) / np.sqrt(
            (self.b_px * np.cos(psi)) ** 2 + (self.a_px * np.sin(psi)) ** 2
        )

    def radius_along(self, cx_px: float, cy_px: float, theta: np.ndarray) -> np.ndarray:
        """Distance from (cx_px, cy_px) to the ellipse along the directions ``theta`` (rad)."""
        a, b, c, d, e, f = self.conic
        u, v = np.cos(theta), np.sin(theta)
        qa = a * u * u + b * u * v + c * v * v
        qb = 2 * a * cx_px * u + b * (cx_px * v + cy_px * u) + 2 * c * cy_px * v + d * u + e * v
        qc = a * cx_px**2 + b * cx_px * cy_px + c * cy_px**2 + d * cx_px + e * cy_px + f
        disc = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
        return np.maximum((-qb + disc) / (2 * qa), (-qb - disc) / (2 * qa))


def fit_ellipse_direct(points_xy: np.ndarray) -> EllipseFit | None:
    """Direct least-squares ellipse fit (Fitzgibbon 1999; Halir & Flusser 1998).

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


def _ellipse_from_conic(conic: tuple, points_xy: np.ndarray) -> EllipseFit | None:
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
    residual = sampson_distance(conic, points_xy)
    return EllipseFit(
        cx_px=cx,
        cy_px=cy,
        a_px=float(semi[i_major]),
        b_px=float(semi[1 - i_major]),
        angle_deg=angle,
        residual_px=float(np.sqrt(np.mean(residual**2))),
        n_points=len(points_xy),
        conic=(a, b, c, d, e, f),
    )


def sampson_distance(conic: tuple, points_xy: np.ndarray) -> np.ndarray:
    """First-order geometric distance |F| / |grad F| of points to a conic, px."""
    a, b, c, d, e, f = conic
    x, y = points_xy[:, 0], points_xy[:, 1]
    val = a * x * x + b * x * y + c * y * y + d * x + e * y + f
    gx = 2 * a * x + b * y + d
    gy = b * x + 2 * c * y + e
    return np.abs(val) / np.maximum(np.hypot(gx, gy), 1e-12)


def fit_ellipse_robust(
    points_xy: np.ndarray, *, n_sigma: float = 3.0, floor_px: float = 0.5
) -> tuple[EllipseFit | None, np.ndarray]:
    """Direct fit, drop points beyond ``max(n_sigma x robust sigma, floor_px)``, refit.

    Returns the fit and the boolean inlier mask over ``points_xy``.
    """
    inliers = np.ones(len(points_xy), dtype=bool)
    fit = fit_ellipse_direct(points_xy)
    if fit is None:
        return None, inliers
    dist = sampson_distance(fit.conic, points_xy)
    sigma = 1.4826 * _median(dist)
    inliers = dist <= max(n_sigma * sigma, floor_px)
    if inliers.sum() < len(points_xy) and inliers.sum() >= 6:
        refit = fit_ellipse_direct(points_xy[inliers])
        if refit is not None:
            fit = refit
    return fit, inliers


def ellipse_area_perimeter_px(a_px: float, b_px: float) -> tuple[float, float]:
    """Exact area ``pi a b`` and perimeter ``4 a E(1 - b^2/a^2)`` of an ellipse (semi-axes)."""
    a, b = max(a_px, b_px), min(a_px, b_px)
    return math.pi * a * b, 4.0 * a * float(ellipe(1.0 - (b / a) ** 2))


@dataclass(frozen=True)
class BackgroundModel:
    """Pre-roll background and needle mask.

    Attributes
    ----------
    image : (H, W) float32
        Mean pre-roll frame, grey levels.
    needle_mask : (H, W) bool
        Dilated needle bar (dark relative to the flat illumination).
    small : (h, w) float32
        ``image`` subsampled by :func:`onset_step` (for the onset detector).
    n_frames : int
        Frames averaged.
    """

    image: np.ndarray
    needle_mask: np.ndarray
    small: np.ndarray
    n_frames: int


def build_background(
    mean_image: np.ndarray,
    *,
    n_frames: int = 1,
    needle_contrast: float = 0.25,
    needle_margin_px: float = 2.0,
) -> BackgroundModel:
    """Background model from a mean pre-roll frame.

    Parameters
    ----------
    mean_image : (H, W) array
        Mean of the frames before the bubble, grey levels.
    n_frames : int
        How many frames ``mean_image`` averages (bookkeeping).
    needle_contrast : float
        A pixel is needle when it is darker than ``1 - needle_contrast`` times the local
        flat illumination (grey closing of the background wider than the needle).
    needle_margin_px : float
        Dilation of the needle mask, px (PSF tails and the bar's blurred edges).
    """
    image = np.asarray(mean_image, dtype=np.float32)
    if image.ndim != 2 or min(image.shape) < 8:
        raise ValueError(f"background must be a 2-D frame of at least 8x8 px, got {image.shape}")
    step = onset_step(image.shape)
    small = np.ascontiguousarray(image[::step, ::step])
    # The closing fills dark structures narrower than the kernel: the needle, not the
    # vignetting, which is smooth on that scale. Done subsampled, compared at full size.
    k = max(5, int(2 * round(min(small.shape) / 12) + 1))
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    flat_small = cv2.morphologyEx(small, cv2.MORPH_CLOSE, kernel)
    dark_small = small < (1.0 - needle_contrast) * flat_small
    mask = np.zeros(image.shape, dtype=np.uint8)
    r = int(math.ceil(needle_margin_px))
    if dark_small.any():
        # Full-resolution comparison only around the dark region found subsampled.
        rows, cols = np.nonzero(dark_small)
        pad = 2 * step + r + 2
        y0, y1 = max(0, rows.min() * step - pad), min(image.shape[0], rows.max() * step + pad)
        x0, x1 = max(0, cols.min() * step - pad), min(image.shape[1], cols.max() * step + pad)
        flat = cv2.resize(
            flat_small, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR
        )
        box = image[y0:y1, x0:x1] < (1.0 - needle_contrast) * flat[y0:y1, x0:x1]
        mask[y0:y1, x0:x1] = box
        if r > 0:
            disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
            mask[y0:y1, x0:x1] = cv2.dilate(mask[y0:y1, x0:x1], disk)
    return BackgroundModel(
        image=image, needle_mask=mask.astype(bool), small=small, n_frames=int(n_frames)
    )


@dataclass(frozen=True)
class Blob:
    """Coarse detection: centre (px), radius from the bounding box (px), area (px^2)."""

    cx_px: float
    cy_px: float
    radius_px: float
    area_px2: float


def detect_blob(
    frame: np.ndarray,
    background: BackgroundModel,
    *,
    onset_contrast: float = 0.15,
    min_radius_px: float = 4.0,
) -> Blob | None:
    """Largest region darker than the background on a subsampled ratio image.

    The subsampling is :func:`onset_step` (plain decimation: a 3x3 mean on the decimated
    ratio image then lowers the noise).

    Parameters
    ----------
    frame : (H, W) uint8 or float
    background : BackgroundModel
    onset_contrast : float
        Darkening (fraction of the background, after the drift gain) that counts as bubble.
    min_radius_px : float
        Smallest equivalent radius (full-resolution px) reported.

    Returns
    -------
    Blob or None
    """
    return _blob(frame, background.small, onset_contrast, min_radius_px)


def _blob(
    frame: np.ndarray, small_bg: np.ndarray, onset_contrast: float, min_radius_px: float = 4.0
) -> Blob | None:
    step = onset_step(frame.shape)
    small = frame[::step, ::step].astype(np.float32)
    ratio = small / np.maximum(small_bg, 1.0)
    gain = float(np.median(ratio[::4, ::4]))
    if not gain > 0:
        return None
    ratio = cv2.blur(ratio, (3, 3))
    mask = (ratio < (1.0 - onset_contrast) * gain).astype(np.uint8)
    if not mask.any():
        return None
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    # The rim is dark, the centre is not: the bounding box is a better size than the area.
    w = stats[i, cv2.CC_STAT_WIDTH] * step
    h = stats[i, cv2.CC_STAT_HEIGHT] * step
    radius = 0.25 * (w + h)
    if radius < min_radius_px:
        return None
    x0 = stats[i, cv2.CC_STAT_LEFT] * step
    y0 = stats[i, cv2.CC_STAT_TOP] * step
    return Blob(
        cx_px=float(x0 + (w - step) / 2),
        cy_px=float(y0 + (h - step) / 2),
        radius_px=float(radius),
        area_px2=float(stats[i, cv2.CC_STAT_AREA] * step**2),
    )


@dataclass(frozen=True)
class FrameMeasure:
    """Outline measures of one frame, px.

    Attributes
    ----------
    ok : bool
        True when quality is ``ok`` or ``clipped``.
    reason : str
        Why not ok (empty when ok).
    quality : str
        ``ok``, ``clipped``, ``unsure`` or ``no_bubble`` (see module docstring).
    clipped : bool
        Some rays left the frame before reaching background.
    area_px2, perimeter_px, r_eff_px : float
        Outline area, perimeter and ``2A/P`` (eq. 11); NaN unless ok.
    ellipse : EllipseFit or None
    points_xy : (N, 2) float array
        Sub-pixel edge points found (all, fitted or not), for QC.
    used : (N,) bool
        Which of ``points_xy`` entered the final fit.
    n_rays : int
    valid_fraction : float
        Fraction of rays with an edge point usable for the fit.
    needle_fraction : float
        Fraction of rays whose edge point lies on the needle.
    level : float
        Half level used (ratio units, gain-corrected).
    rim_contrast : float
        ``1 - rim level`` (ratio units); 0 means no lens.
    path : str
        ``cheap`` or ``robust``.
    edge_width_px : float
        Median 25-75 % width of the edge along the rays, px.
    """

    ok: bool
    reason: str
    quality: str
    clipped: bool
    area_px2: float
    perimeter_px: float
    r_eff_px: float
    ellipse: EllipseFit | None
    points_xy: np.ndarray
    used: np.ndarray
    n_rays: int
    valid_fraction: float
    needle_fraction: float
    level: float
    rim_contrast: float
    path: str = "cheap"
    edge_width_px: float = math.nan


def _no_measure(
    reason: str, quality: str = "no_bubble", n_rays: int = 0, path: str = "cheap"
) -> FrameMeasure:
    return FrameMeasure(
        ok=False,
        reason=reason,
        quality=quality,
        clipped=False,
        area_px2=math.nan,
        perimeter_px=math.nan,
        r_eff_px=math.nan,
        ellipse=None,
        points_xy=np.zeros((0, 2)),
        used=np.zeros(0, dtype=bool),
        n_rays=n_rays,
        valid_fraction=0.0,
        needle_fraction=0.0,
        level=math.nan,
        rim_contrast=0.0,
        path=path,
    )


def _clamp(values, lo, hi):
    """``np.clip`` without its per-call overhead (it dominates on arrays this small)."""
    return np.minimum(np.maximum(values, lo), hi)


def _median(values: np.ndarray) -> float:
    """Median (upper for even sizes) by partition: np.median's overhead dominates here."""
    k = len(values) // 2
    return float(np.partition(values, k)[k])


def _bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples (float32) of ``image`` at float32 coordinates, clamped to the frame.

    ``cv2.remap`` on the image as it is: no float copy of a whole uint8 frame (which would
    cost more than the measurement). For uint8 it rounds each sample to a grey level; that
    adds 0.29 grey levels RMS, against ~3 of sensor noise and ~130 of edge contrast
    (0.006 px per edge point).
    """
    out = cv2.remap(image, x, y, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.astype(np.float32, copy=False)


def _outer_crossing(profile: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Outermost upward crossing of ``level`` along each row of ``profile``.

    Returns (sub-sample index, found) per row; the index is fractional (linear
    interpolation between the two samples that straddle the level).
    """
    below = profile < level
    up = below[:, :-1] & ~below[:, 1:]
    n = up.shape[1]
    # Index of the last True per row (argmax on the reversed array).
    last = n - 1 - np.argmax(up[:, ::-1], axis=1)
    rows = np.arange(len(profile))
    found = up[rows, last]
    p0 = profile[rows, last]
    p1 = profile[rows, last + 1]
    frac = _clamp((level - p0) / np.where(p1 != p0, p1 - p0, 1.0), 0.0, 1.0)
    return last + frac, found


def measure_frame(
    frame: np.ndarray,
    background: BackgroundModel,
    *,
    centre_xy_px: tuple[float, float],
    radius_px: float,
    prior: EllipseFit | None = None,
    band_px: float | None = None,
    band_shift_px: float = 0.0,
    n_rays: int | None = None,
    level: float | None = None,
    n_harmonics: int = 24,
    max_rays: int = 128,
    sample_step_px: float = 1.0,
    n_level_passes: int = 2,
    min_valid_fraction: float = 0.5,
    max_residual_px: float = 0.35,
    max_edge_width_px: float = 4.0,
    max_edge_width_fraction: float = 0.10,
    min_semi_minor_px: float = 9.0,
    min_rim_contrast: float = 0.12,
    path: str = "cheap",
) -> FrameMeasure:
    """Measure the bubble outline in one frame by sub-pixel edge search along rays.

    Parameters
    ----------
    frame : (H, W) uint8 or float array
        Gray frame.
    background : BackgroundModel
        From :func:`build_background`.
    centre_xy_px : (float, float)
        Ray origin (x, y), px: inside the bubble (previous centre, blob centre).
    radius_px : float
        Expected outline radius, px (previous fit, blob size).
    prior : EllipseFit, optional
        Expected outline: the search band follows it, ray by ray.
    band_px : float, optional
        Half-width of the search band around the expected radius, px; None searches
        each ray from the centre out to ``2 radius_px + 10`` px (the robust path).
    band_shift_px : float
        Expected growth since ``prior``, px: the band is centred on prior + shift.
    n_rays : int, optional
        Number of rays; default ``clip(2 pi radius / 1.5 px, 64, max_rays)``.
    level : float, optional
        First-pass half level (ratio units), e.g. the previous frame's; default halfway
        between 1 and the 5th percentile of the ratio samples.
    n_harmonics : int
        Fourier harmonics kept in r(theta) for A and P (at most n_rays / 4).
    max_rays : int
        Cap of the default ray count: beyond ~128 rays the per-ray noise is averaged out
        and the cost grows linearly.
    sample_step_px : float
        Spacing of the samples along a ray, px.
    n_level_passes : int
        Re-measurements of the half level (each followed by a new crossing search);
        1 suffices when ``level`` comes from the previous frame.
    min_valid_fraction : float
        Below this fraction of usable rays the frame is ``unsure``.
    max_residual_px : float
        Above this RMS fit residual the frame is ``unsure``. Sensor noise and CRF 16 give
        0.03-0.15 px; at 640x360 CRF 33 gives ~0.3 px for R_eff errors of ~0.5 %, CRF 38
        ~0.5 px for ~2 % (benchmarks/bench_vision_stability.py).
    max_edge_width_px, max_edge_width_fraction : float
        Above a median 25-75 % edge width of ``min(max_edge_width_px,
        max_edge_width_fraction * b)`` (b the semi-minor axis; never below 1.5 px) the
        outline is motion-blurred: ``unsure``. A blur that is a sizeable fraction of the
        radius smears the thin rim of a small bubble and biases its half level outward
        (+7 % in R_eff at the onset of the fastest demo sample at 640 px, width 19 % of b;
        -2.7 % at 1920 px, width 3.9 px = 12 % of b; below 0.4 % once the width is < 4 %).
    min_semi_minor_px : float
        Below this semi-minor axis the rim is too thin to sample clear of the PSF:
        ``unsure`` (R_eff error 1.9 % at b = 7 px, 0.5 % at b = 10.5 px).
    min_rim_contrast : float
        Below this ``1 - rim/background`` there is no lens (``no_bubble``).
    path : str
        Label stored in the result (``cheap`` or ``robust``).

    Returns
    -------
    FrameMeasure
    """
    frame = np.ascontiguousarray(frame)  # cv2.remap needs unit column stride
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D gray, got shape {frame.shape}")
    if frame.shape != background.image.shape:
        raise ValueError(f"frame shape {frame.shape} != background {background.image.shape}")
    if not (np.isfinite(radius_px) and radius_px > 0):
        raise ValueError(f"radius_px must be positive, got {radius_px}")
    height, width = frame.shape
    cx, cy = (float(v) for v in centre_xy_px)
    if n_rays is None:
        n_rays = int(_clamp(round(2 * math.pi * radius_px / 1.5), 64, max_rays))
    theta = np.linspace(0.0, 2 * math.pi, n_rays, endpoint=False)
    ux, uy = np.cos(theta), np.sin(theta)

    if band_px is None:
        r_lo = np.full(n_rays, 0.0)
        r_hi = np.full(n_rays, 2.0 * radius_px + 10.0)
    else:
        if prior is None:
            r_mid = np.full(n_rays, radius_px)
        elif (cx, cy) == (prior.cx_px, prior.cy_px):
            r_mid = prior.polar_radius(theta)
        else:
            r_mid = prior.radius_along(cx, cy, theta)
        r_mid = r_mid + band_shift_px
        r_lo = np.maximum(r_mid - band_px, 0.0)
        r_hi = r_mid + band_px
    step = float(sample_step_px)
    n_samples = int(math.ceil((r_hi - r_lo).max() / step)) + 1
    s = (r_lo[:, None] + step * np.arange(n_samples)[None, :]).astype(np.float32)
    xs = np.float32(cx) + ux[:, None].astype(np.float32) * s
    ys = np.float32(cy) + uy[:, None].astype(np.float32) * s
    inside = (xs >= 0) & (xs <= width - 1) & (ys >= 0) & (ys <= height - 1)
    ratio = _bilinear(frame, xs, ys) / np.maximum(_bilinear(background.image, xs, ys), 1.0)

    # Gain (drift) from the outer end of the rays that stay in the frame.
    outer = ratio[:, -max(3, n_samples // 8) :][inside[:, -max(3, n_samples // 8) :]]
    if outer.size < 8:
        return _no_measure("rays leave the frame", "unsure", n_rays, path)
    gain = _median(outer)
    ratio /= gain
    # Outside the frame the profile is treated as background so that a ray leaving the
    # frame produces no crossing there; such rays are marked clipped below.
    ratio[~inside] = 1.0

    if level is None:
        # First pass halfway between background and the darkest 5 % of the samples (the
        # rim), so that a faint lens is not missed by a fixed level.
        flat = ratio.reshape(-1)
        k = len(flat) // 20
        lev = 0.5 * (1.0 + float(np.partition(flat, k)[k]))
    else:
        lev = float(level)
    # The rim is sampled deep enough inside the edge to be clear of the PSF tail
    # (Phi(-2 / 0.7) = 0.2 % of the step), and shallow enough to stay on the rim of a
    # small bubble (the scene's rim is flat over the outer 20 % of the radius): per ray,
    # clip(0.15 r, 2 px, 4 px).
    rows = np.arange(n_rays)
    needle = background.needle_mask
    bg_level = 1.0
    idx, found = _outer_crossing(ratio, lev)
    for _ in range(n_level_passes):
        # Levels are measured off the needle: there the ratio of two bilinear samples
        # across the bar's sharp edges is not the ratio of the underlying images.
        r_first = r_lo + idx * step
        xi = _clamp(np.rint(cx + ux * r_first).astype(int), 0, width - 1)
        yi = _clamp(np.rint(cy + uy * r_first).astype(int), 0, height - 1)
        found_clear = found & ~needle[yi, xi]
        if found_clear.sum() < 6:
            break
        # Re-measure rim (d_in_px inside) and background (4 px outside) next to the edge,
        # then the half level between.
        d_in_px = _clamp(0.15 * r_first, 2.0, 4.0)
        i_in = _clamp(np.rint(idx - d_in_px / step).astype(int), 0, n_samples - 1)
        i_out = _clamp(np.rint(idx + 4.0 / step).astype(int), 0, n_samples - 1)
        rim = _median(ratio[rows[found_clear], i_in[found_clear]])
        bg = _median(ratio[rows[found_clear], i_out[found_clear]])
        if not (bg - rim) >= min_rim_contrast:
            return _no_measure(f"no rim (contrast {bg - rim:.3f})", "no_bubble", n_rays, path)
        lev, bg_level = 0.5 * (rim + bg), bg
        idx, found = _outer_crossing(ratio, lev)
    rim_contrast = 1.0 - (2 * lev - 1.0)
    if found.sum() < 6:
        return _no_measure("no edge found", "no_bubble", n_rays, path)

    r_edge = r_lo + idx * step
    ex, ey = cx + ux * r_edge, cy + uy * r_edge
    # A ray is clipped when the bubble reaches the frame border along it: no crossing and
    # the last sample in the frame still below the level, or the edge at the border, or
    # background not confirmed inside the frame beyond the edge.
    i_last = _clamp(inside.sum(axis=1) - 1, 0, n_samples - 1)
    runs_out = ~inside[:, -1] & (ratio[rows, i_last] < lev)
    i_conf = _clamp(np.ceil(idx + 3.0 / step).astype(int), 0, n_samples - 1)
    conf_inside = inside[rows, i_conf]
    near_border = (
        (ex < _BORDER_PX)
        | (ex > width - 1 - _BORDER_PX)
        | (ey < _BORDER_PX)
        | (ey > height - 1 - _BORDER_PX)
    )
    clipped_ray = (runs_out & ~found) | (found & (near_border | ~conf_inside))
    exi = _clamp(np.rint(ex).astype(int), 0, width - 1)
    eyi = _clamp(np.rint(ey).astype(int), 0, height - 1)
    on_needle = found & needle[eyi, exi]
    # A crossing at either end of the band means the outline may lie outside the band.
    margin = 2.0 / step
    at_band_edge = found & (((idx < margin) & (r_lo > 0)) | (idx > n_samples - 1 - margin))
    usable = found & ~clipped_ray & ~on_needle & ~at_band_edge
    valid_fraction = float(usable.mean())
    needle_fraction = float(on_needle.mean())
    points = np.column_stack([ex, ey])
    if usable.sum() < 6:
        return _no_measure("too few edge points", "unsure", n_rays, path)
    fit, inl = fit_ellipse_robust(points[usable])
    used = np.zeros(n_rays, dtype=bool)
    if fit is None:
        return _no_measure("ellipse fit failed", "unsure", n_rays, path)
    used[np.nonzero(usable)[0][inl]] = True
    clipped = bool(clipped_ray.any())

    reasons = []
    if fit.residual_px > max_residual_px:
        reasons.append(f"fit residual {fit.residual_px:.2f} px > {max_residual_px}")
    # Clipped and needle rays are expected gaps; judge the coverage on the others.
    expected = ~(clipped_ray | on_needle)
    coverage = used[expected].mean() if expected.any() else 0.0
    if coverage < min_valid_fraction or used.sum() < 0.25 * n_rays:
        reasons.append(f"edge found on {used.sum()} of {n_rays} rays")
    if not fit.a_px < 4 * max(width, height):
        reasons.append("implausible ellipse")
    if fit.b_px < min_semi_minor_px:
        reasons.append(f"too small (b = {fit.b_px:.1f} px < {min_semi_minor_px})")
    # Edge width (25 % to 75 % of the rim-to-background step): ~1.35 sigma of the PSF on a
    # sharp frame (0.9 px here); motion blur of a fast-moving outline widens it, and moves
    # the half-level crossing off the mid-exposure outline.
    # Searched in a window of +/- 4 px around each edge point, so that background noise
    # dipping below the 75 % level farther out is not taken for the edge.
    rim_level = 2 * lev - bg_level
    half = int(math.ceil(4.0 / step))
    cols = _clamp(np.rint(idx).astype(int)[:, None] + np.arange(-half, half + 1), 0, n_samples - 1)
    window = ratio[rows[:, None], cols]
    idx25, f25 = _outer_crossing(window, rim_level + 0.25 * (bg_level - rim_level))
    idx75, f75 = _outer_crossing(window, rim_level + 0.75 * (bg_level - rim_level))
    both = used & f25 & f75
    edge_width_px = _median((idx75 - idx25)[both]) * step if both.sum() >= 6 else math.nan
    width_limit_px = min(max_edge_width_px, max_edge_width_fraction * fit.b_px)
    if edge_width_px > max(width_limit_px, 1.5):
        reasons.append(f"edge width {edge_width_px:.1f} px > {width_limit_px:.1f} (blurred)")

    if clipped:
        area, perim = ellipse_area_perimeter_px(fit.a_px, fit.b_px)
    else:
        area, perim = _polar_area_perimeter(fit, theta, ex, ey, used, n_harmonics)
    quality = "clipped" if clipped else "ok"
    if reasons:
        return FrameMeasure(
            ok=False,
            reason="; ".join(reasons),
            quality="unsure",
            clipped=clipped,
            area_px2=math.nan,
            perimeter_px=math.nan,
            r_eff_px=math.nan,
            ellipse=fit,
            points_xy=points[found],
            used=used[found],
            n_rays=n_rays,
            valid_fraction=valid_fraction,
            needle_fraction=needle_fraction,
            level=lev,
            rim_contrast=rim_contrast,
            path=path,
            edge_width_px=edge_width_px,
        )
    return FrameMeasure(
        ok=True,
        reason="",
        quality=quality,
        clipped=clipped,
        area_px2=area,
        perimeter_px=perim,
        r_eff_px=2.0 * area / perim,
        ellipse=fit,
        points_xy=points[found],
        used=used[found],
        n_rays=n_rays,
        valid_fraction=valid_fraction,
        needle_fraction=needle_fraction,
        level=lev,
        rim_contrast=rim_contrast,
        path=path,
        edge_width_px=edge_width_px,
    )


def _polar_area_perimeter(
    fit: EllipseFit,
    theta_rays: np.ndarray,
    ex: np.ndarray,
    ey: np.ndarray,
    used: np.ndarray,
    n_harmonics: int,
) -> tuple[float, float]:
    """A and P of the smoothed polar outline about the ellipse centre, px^2 and px."""
    n = len(theta_rays)
    cx, cy = fit.cx_px, fit.cy_px
    # Re-express the used points in polar form about the fitted centre, on a uniform grid:
    # the rays were cast from a slightly different origin.
    phi = np.arctan2(ey[used] - cy, ex[used] - cx) % (2 * math.pi)
    rad = np.hypot(ex[used] - cx, ey[used] - cy)
    grid = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    r_fit = fit.polar_radius(grid)
    order = np.argsort(phi)
    phi, resid = phi[order], (rad - fit.polar_radius(phi))[order]
    # Interpolate the residual to the ellipse (periodically) and add it back; gaps (needle,
    # rejected rays) get the ellipse itself, because the residual decays to 0 over them.
    resid_grid = np.interp(grid, phi, resid, period=2 * math.pi)
    gap = _gap_mask(grid, phi)
    resid_grid[gap] = 0.0
    r = r_fit + resid_grid
    spec = np.fft.rfft(r)
    k = np.arange(len(spec))
    spec[k > min(n_harmonics, n // 4)] = 0.0
    r_s = np.fft.irfft(spec, n)
    dr = np.fft.irfft(1j * k * spec, n)
    dtheta = 2 * math.pi / n
    area = 0.5 * float(np.sum(r_s**2)) * dtheta
    perim = float(np.sum(np.sqrt(r_s**2 + dr**2))) * dtheta
    return area, perim


def _gap_mask(grid: np.ndarray, phi_sorted: np.ndarray) -> np.ndarray:
    """Grid angles that lie in a gap wider than 3 grid steps between used points."""
    if len(phi_sorted) < 2:
        return np.ones(len(grid), dtype=bool)
    step = 2 * math.pi / len(grid)
    ext = np.concatenate([phi_sorted, [phi_sorted[0] + 2 * math.pi]])
    gaps = np.diff(ext)
    big = np.nonzero(gaps > 3 * step)[0]
    mask = np.zeros(len(grid), dtype=bool)
    for i in big:
        lo, hi = ext[i], ext[i + 1]
        g = grid + 2 * math.pi * (grid < lo)
        mask |= (g > lo + step) & (g < hi - step)
    return mask


@dataclass(frozen=True)
class QCFrame:
    """One frame kept for a QC drawing.

    Attributes
    ----------
    frame_index : int
    image : (H, W) uint8
        The frame as read (a reference, not a copy).
    row : dict
        Its row of ``MovieResult.frames``.
    needle_mask : (H, W) bool or None
        Needle pixels left out of the fit.
    points_xy : (N, 2) float or None
        Sub-pixel edge points found on the frame, px.
    """

    frame_index: int
    image: np.ndarray
    row: dict
    needle_mask: np.ndarray | None
    points_xy: np.ndarray | None = None


@dataclass(frozen=True)
class MovieResult:
    """Result of :func:`segment_movie`.

    Attributes
    ----------
    frames : pandas.DataFrame
        One row per frame read: contract frame columns (mm, s, deg) + ``clipped`` (0/1),
        ``quality``, ``fit_residual_px``, ``method`` (``rays-cheap`` / ``rays-robust``:
        which path measured the frame). Undetected frames keep their row with NaN measures.
    onset_frame, collapse_frame : int or None
        First frame of the bubble (growth t = 0) and first frame after it where the
        bubble is gone or broken up; None when not seen.
    ok : bool
    reason : str
    n_frames : int
        Frames read.
    qc : list of QCFrame
        A few frames for :func:`draw_qc`.
    background : BackgroundModel or None
    """

    frames: pd.DataFrame
    onset_frame: int | None
    collapse_frame: int | None
    ok: bool
    reason: str
    n_frames: int
    qc: list = field(default_factory=list)
    background: BackgroundModel | None = None

    @property
    def qc_frames(self) -> list:
        """Alias of ``qc`` (DESIGN.md name)."""
        return self.qc


def _row(index: int, fps: float, mm_per_px: float, m: FrameMeasure | None, quality: str) -> dict:
    row = dict.fromkeys(FRAME_COLUMNS, math.nan)
    row.update(frame=index, time_s=index / fps, detected=0, clipped=0, quality=quality)
    row.update(fit_residual_px=math.nan, method="")
    if m is None:
        return row
    row["method"] = f"rays-{m.path}"
    if m.ellipse is not None:
        row["fit_residual_px"] = m.ellipse.residual_px
        row["centroid_x_mm"] = m.ellipse.cx_px * mm_per_px
        row["centroid_y_mm"] = m.ellipse.cy_px * mm_per_px
    if m.quality in ("ok", "clipped", "unsure"):
        row["detected"] = 1
        row["quality"] = m.quality
        row["clipped"] = int(m.clipped)
    if m.ok:
        e = m.ellipse
        row.update(
            area_mm2=m.area_px2 * mm_per_px**2,
            perimeter_mm=m.perimeter_px * mm_per_px,
            r_eff_mm=m.r_eff_px * mm_per_px,
            major_mm=2 * e.a_px * mm_per_px,
            minor_mm=2 * e.b_px * mm_per_px,
            ar=e.a_px / e.b_px,
            angle_deg=e.angle_deg,
        )
    return row


def _better(a: FrameMeasure, b: FrameMeasure) -> FrameMeasure:
    """The more trustworthy of two measures of the same frame."""
    if a.ok != b.ok:
        return a if a.ok else b
    ra = a.ellipse.residual_px if a.ellipse is not None else math.inf
    rb = b.ellipse.residual_px if b.ellipse is not None else math.inf
    return a if (a.valid_fraction, -ra) >= (b.valid_fraction, -rb) else b


def segment_movie(
    frames: Iterable[np.ndarray],
    *,
    fps: float,
    um_per_px: float,
    n_background: int = 10,
    n_confirm: int = 3,
    n_qc_frames: int = 4,
    onset_contrast: float = 0.15,
    max_residual_px: float = 0.35,
    min_valid_fraction: float = 0.5,
    robust_only: bool = False,
) -> MovieResult:
    """Segment a streamed movie: background, onset, tracked outline, collapse.

    Parameters
    ----------
    frames : iterable of (H, W) arrays
        Gray frames in order (e.g. :func:`cavrheo.video.iter_frames`); consumed once.
        A :class:`cavrheo.video.MovieError` raised by the iterable ends the movie with
        ``ok=False`` and its message as the reason (the rows read so far are kept).
        QC frames are kept by reference: the iterable must yield a new array per frame.
    fps : float
        Capture frame rate, frames/s (time = frame index / fps).
    um_per_px : float
        Image scale, micrometres per pixel.
    n_background : int
        Pre-roll frames averaged into the background model (fewer if the bubble
        appears sooner; the first frame must be bubble-free).
    n_confirm : int
        Consecutive frames that confirm an onset or a collapse.
    n_qc_frames : int
        Frames kept for QC drawings.
    onset_contrast : float
        Darkening that the blob detector counts as bubble (fraction of background).
    max_residual_px, min_valid_fraction : float
        Thresholds of the cheap-path check and of the ``unsure`` flag
        (see :func:`measure_frame`).
    robust_only : bool
        Measure every frame on the robust path (for benchmarks of the switching rule).

    Returns
    -------
    MovieResult
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive finite number, got {fps!r}")
    if not (np.isfinite(um_per_px) and um_per_px > 0):
        raise ValueError(f"um_per_px must be a positive finite number, got {um_per_px!r}")
    if n_background < 1 or n_confirm < 1 or n_qc_frames < 0:
        raise ValueError("n_background and n_confirm must be >= 1, n_qc_frames >= 0")
    mm_per_px = um_per_px / 1000.0
    opts = dict(max_residual_px=max_residual_px, min_valid_fraction=min_valid_fraction)
    rows: list[dict] = []
    acc: np.ndarray | None = None
    n_acc = 0
    model: BackgroundModel | None = None
    prior: EllipseFit | None = None
    growth_px = 0.0
    level: float | None = None
    candidate: int | None = None  # first frame of the current run of good frames
    onset: int | None = None
    fail_run: list[int] = []  # frames since the last good one, after the onset
    qc = _QCKeeper(n_qc_frames)
    ok, reason = True, ""
    shape = None
    index = -1
    iterator = iter(frames)
    while True:
        try:
            frame = next(iterator)
        except StopIteration:
            break
        except MovieError as err:
            ok, reason = False, str(err)
            break
        index += 1
        frame = np.asarray(frame)
        if frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        if shape is None:
            shape = frame.shape
        elif frame.shape != shape:
            ok, reason = False, f"frame {index}: size {frame.shape} != first frame {shape}"
            break
        if onset is not None and _collapse_settled(rows, fail_run, n_confirm):
            rows.append(_row(index, fps, mm_per_px, None, "collapsed"))
            continue

        if model is None:
            # Pre-roll: a frame joins the background until one shows a bubble.
            step = onset_step(frame.shape)
            small_bg = None if acc is None else acc[::step, ::step] / np.float32(n_acc)
            blob = None if small_bg is None else _blob(frame, small_bg, onset_contrast)
            if blob is None:
                if acc is None:
                    acc = frame.astype(np.float32)
                else:
                    cv2.accumulate(frame, acc)  # in place; 4x faster than cv2.add to uint16
                n_acc += 1
                if n_acc >= n_background:
                    model = build_background(acc / np.float32(n_acc), n_frames=n_acc)
                    acc = None
                rows.append(_row(index, fps, mm_per_px, None, "no_bubble"))
                continue
            model = build_background(acc / np.float32(n_acc), n_frames=n_acc)
            acc = None

        m = None
        if prior is not None and not robust_only:
            m = measure_frame(
                frame,
                model,
                centre_xy_px=(prior.cx_px, prior.cy_px),
                radius_px=prior.a_px,
                prior=prior,
                band_px=max(4.0, 0.06 * prior.a_px, 2.0 * growth_px),
                band_shift_px=growth_px,
                level=level,
                n_level_passes=1,
                **opts,
            )
        blob = None
        if m is None or not m.ok:
            blob = _blob(frame, model.small, onset_contrast)
            if blob is not None or prior is not None:
                if blob is None:
                    centre, radius = (prior.cx_px, prior.cy_px), prior.a_px
                else:
                    centre = (blob.cx_px, blob.cy_px)
                    radius = max(blob.radius_px, prior.a_px if prior is not None else 0.0)
                robust = measure_frame(
                    frame, model, centre_xy_px=centre, radius_px=radius, path="robust", **opts
                )
                m = robust if m is None else _better(m, robust)

        good = m is not None and m.ok
        before = "no_bubble" if onset is None else "lost"
        row = _row(index, fps, mm_per_px, m, before)
        if not row["detected"] and blob is not None and candidate is not None:
            # A tracked bubble still visible as a dark blob but without a measurable
            # outline (e.g. the motion-blurred frame of the collapse) is still there.
            row.update(detected=1, quality="unsure")
            row.update(centroid_x_mm=blob.cx_px * mm_per_px, centroid_y_mm=blob.cy_px * mm_per_px)
        rows.append(row)
        # Onset counts every frame with an outline (an unsure, motion-blurred first frame
        # is still the first frame of the bubble); tracking and collapse need good ones.
        if row["detected"] and onset is None:
            candidate = index if candidate is None else candidate
            if index - candidate + 1 >= n_confirm:
                onset = candidate
        elif onset is None:
            candidate, prior, growth_px = None, None, 0.0
            qc.clear()
        if good:
            growth_px = 0.0 if prior is None else max(m.ellipse.a_px - prior.a_px, 0.0)
            prior, level = m.ellipse, m.level
            fail_run = []
            qc.offer(index, candidate, frame, row, m, model)
        elif onset is not None:
            fail_run.append(index)

    n_frames = index + 1
    if onset is None and candidate is not None:
        onset = candidate  # a bubble seen in the last frames, too few to confirm
    collapse = _collapse_frame(rows, fail_run, n_confirm) if onset is not None else None
    if collapse is not None:
        for r in rows[collapse:]:
            if r["detected"] == 0:
                r["quality"] = "collapsed"
    table = pd.DataFrame(rows, columns=[*FRAME_COLUMNS, *EXTRA_COLUMNS])
    table["detected"] = table["detected"].astype(int)
    table["clipped"] = table["clipped"].astype(int)
    if ok and n_frames == 0:
        ok, reason = False, "no frames"
    elif ok and onset is None:
        ok, reason = False, "no bubble detected"
    return MovieResult(
        frames=table,
        onset_frame=onset,
        collapse_frame=collapse,
        ok=ok,
        reason=reason,
        n_frames=n_frames,
        qc=qc.frames(),
        background=model,
    )


def _collapse_frame(rows: list[dict], fail_run: list[int], n_confirm: int) -> int | None:
    """First frame of the final run of >= n_confirm failed frames; its first undetected
    frame when it has one (a breaking-up outline is still a bubble), else its start."""
    if len(fail_run) < n_confirm:
        return None
    gone = [i for i in fail_run if rows[i]["detected"] == 0]
    return gone[0] if gone else fail_run[0]


def _collapse_settled(rows: list[dict], fail_run: list[int], n_confirm: int) -> bool:
    """Stop measuring after n_confirm frames without any outline, or 4 n_confirm failures."""
    if len(fail_run) >= 4 * n_confirm:
        return True
    tail = fail_run[-n_confirm:]
    return len(tail) == n_confirm and all(rows[i]["detected"] == 0 for i in tail)


class _QCKeeper:
    """Keeps the first frame of the bubble, frames at ages 2^k, and the latest good frame.

    Holds references (no copies); at most ``n_max + 1`` frames at any time.
    """

    def __init__(self, n_max: int) -> None:
        self.n_max = n_max
        self.fixed: dict[int, QCFrame] = {}
        self.latest: QCFrame | None = None

    def clear(self) -> None:
        self.fixed, self.latest = {}, None

    def offer(self, index, start, frame, row, m, model) -> None:
        if self.n_max == 0:
            return
        entry = QCFrame(index, frame, dict(row), model.needle_mask, m.points_xy)
        age = index - start
        if age == 0 or (age & (age - 1)) == 0:
            self.fixed[index] = entry
            powers = sorted(k for k in self.fixed if k != start)
            while len(self.fixed) > max(self.n_max - 1, 1):
                del self.fixed[powers.pop(0)]
        self.latest = entry

    def frames(self) -> list[QCFrame]:
        keep = dict(self.fixed)
        if self.latest is not None:
            keep[self.latest.frame_index] = self.latest
        return [keep[k] for k in sorted(keep)][-self.n_max :] if self.n_max else []


def draw_qc(
    image: np.ndarray,
    row: dict,
    *,
    needle_mask: np.ndarray | None = None,
    um_per_px: float,
    points_xy: np.ndarray | None = None,
) -> np.ndarray:
    """Draw the fitted ellipse (and the excluded needle) on a frame.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8
    row : mapping
        One row of ``MovieResult.frames`` (mm, deg).
    needle_mask : (H, W) bool, optional
        Drawn as a translucent red overlay.
    um_per_px : float
        Image scale, micrometres per pixel.
    points_xy : (N, 2) array, optional
        Edge points, drawn as yellow dots.

    Returns
    -------
    (H, W, 3) uint8 RGB
    """
    if not (np.isfinite(um_per_px) and um_per_px > 0):
        raise ValueError(f"um_per_px must be positive, got {um_per_px!r}")
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {img.dtype}")
    rgb = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if img.ndim == 2 else img.copy()
    if needle_mask is not None:
        red = np.zeros_like(rgb)
        red[..., 0] = 255
        sel = needle_mask.astype(bool)
        rgb[sel] = (0.6 * rgb[sel] + 0.4 * red[sel]).astype(np.uint8)
    px_per_mm = 1000.0 / um_per_px
    major = row.get("major_mm", math.nan)
    if row.get("detected", 0) and np.isfinite(major):
        centre = (row["centroid_x_mm"] * px_per_mm, row["centroid_y_mm"] * px_per_mm)
        axes = (major * px_per_mm / 2, row["minor_mm"] * px_per_mm / 2)
        shift = 4  # cv2 draws with fixed-point sub-pixel coordinates (2^-4 px)
        colour = (255, 160, 0) if row.get("clipped", 0) else (0, 220, 0)
        cv2.ellipse(
            rgb,
            (int(round(centre[0] * 16)), int(round(centre[1] * 16))),
            (int(round(axes[0] * 16)), int(round(axes[1] * 16))),
            float(row["angle_deg"]),
            0,
            360,
            colour,
            1,
            cv2.LINE_AA,
            shift,
        )
    if points_xy is not None and len(points_xy):
        pts = np.rint(np.asarray(points_xy)).astype(int)
        keep = (
            (pts[:, 0] >= 0)
            & (pts[:, 0] < rgb.shape[1])
            & (pts[:, 1] >= 0)
            & (pts[:, 1] < rgb.shape[0])
        )
        rgb[pts[keep, 1], pts[keep, 0]] = (255, 255, 0)
    label = f"f{int(row.get('frame', -1))} {row.get('quality', '')}"
    if np.isfinite(row.get("r_eff_mm", math.nan)):
        label += f" Reff={row['r_eff_mm']:.3f}mm AR={row['ar']:.3f}"
    cv2.putText(rgb, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return rgb
