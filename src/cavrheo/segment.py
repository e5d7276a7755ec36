"""Bubble outlines from transmitted-light movies: background, onset, sub-pixel edge, ellipse.

The scene (``cavrheo.synth.scene``; docs/physics.md section 2): an air bubble in a gel is a
diverging lens, seen from above as a thick dark rim around a brighter centre, pierced by
the dark needle bar whose tip sits in the bubble; the illumination has vignetting and a
slow drift; large bubbles leave the field of view. Real outlines are rough, lobed or
penny-shaped, the interior may carry crack lines and specks, and a bubble may be larger
than the frame: none of that is an error, and R_eff = 2A/P is defined on the outline.

Every threshold below is a field of :class:`SegmentOptions` (config.yaml ``segment:``).

Method (production; ``method`` column ``rays-cheap`` / ``rays-robust``; ``image-fit``: 12d)
-----------------------------------------------------------------------
1. Background model (:func:`build_background`): the mean of the pre-roll frames,
   accumulated while the onset detector sees nothing, frozen after ``n_background`` frames
   or at the onset. The needle is where the background is darker than
   ``1 - needle_contrast`` times its own grey-level closing, dilated by ``needle_margin_px``.
2. Ray samples (:func:`sample_rays`): rays from the current centre estimate
   (``clip(2 pi r / ray_spacing_px, min_rays, max_rays)`` of them), at equal angles, or
   at equal arc length along the previous outline when that has a feature the series
   could not carry (:func:`arc_length_angles`: a tip far beyond the mean radius); the ratio
   ``frame / background`` is sampled bilinearly every ``sample_step_px`` along each ray
   and divided by a scalar gain, the median ratio at the outer end of the rays (drift,
   flash frames). It is evaluated only at the ray samples, never on whole frames.
3. Onset and re-acquisition (:func:`detect_blob`): on a decimated ratio image
   (:func:`onset_step`), the largest connected region darker than ``1 - threshold`` after
   a 3x3 mean gives a centre and a size; ``threshold = max(onset_contrast, onset_noise_k x
   the robust spread of that image)`` (this frame's noise), the needle bar left out.
4. Edge (:func:`find_edge`): the edge point of a ray is the outermost upward crossing of
   the half level between rim and background after at least two samples below it,
   interpolated between the two samples that straddle it in probit units (exact for a
   Gaussian-blurred step, :func:`_probit_fraction`; a straight line would be off by up
   to ~0.02 px depending on where the samples fall): one sub-pixel point per ray;
   searching from the outside in makes the bright centre and crack lines inside the
   bubble irrelevant. The rim level is
   re-measured 1 px ... ``clip(0.15 r, 2, 4)`` px inside the edge, at the depth whose
   median over the rays off the needle is darkest, and the background 1 ... 4 px outside
   it, at the brightest (:func:`_rim_levels`: a thin dark rim, or one fading inward, is
   read at its darkest; sharpening's undershoot is met by its overshoot); there is a rim
   when their difference is at
   least ``min_rim_contrast`` and ``rim_noise_k`` x the per-sample spread there. Levels
   (and the edge width, step 6) come from the rays within 60 deg of the outline's normal
   (:func:`ray_normal_cosine`, from the crossings' slope) when at least 16 are: along a
   grazing ray the samples 4 px inside and outside lie in the blur.
5. Ray classes (:func:`classify_rays`): points on the needle mask, within 1.5 px of the
   frame border, at either end of the search band, or on a ray along which the bubble
   reaches the border (a clipped ray) are left out.
5b. Tips (:func:`refine_gaps`): when points lie off the outline's series (step 8), more
    rays are cast into wide gaps and sharp turns between usable neighbours (sharp turns
    first, however short the chord, searched out to where the flanks meet); one that
    meets the frame border makes the frame clipped.
6. Edge quality (:func:`edge_width_noise`): the median 25-75 % edge width along the rays
   and the edge-position noise of this frame, ``sigma_ratio / slope`` (``sigma_ratio`` the
   robust spread of the background ratio 4 px outside the edge, ``slope`` the edge slope
   implied by the rim contrast and the edge width).
6b. Small bubbles (:func:`rim_unresolved`, :func:`fit_edge_profile`, ``fit_edge_profile``):
    where the rim is not flat at its sample (the background's blurred tail reaches it,
    or the ratio 1.5 blur sd deeper is brighter by over ``rim_flat_fraction`` of the
    contrast: a dark rim no wider than the blur, as on a bubble of b ~ 10 px), the half
    level is off and the crossings lie too far out. The frame's mean edge profile (rays
    near the normal, sampled anew at the same distances from their crossings) is fitted
    by background - blurred rim step + blurred interior rise; the outline points are
    moved onto the fitted edge and out by the blur's ``s^2 kappa / 2``
    (:func:`profile_corrected`); the offset's standard error enters ``r_eff_sd_mm``
    and must be within ``max_clipped_r_eff_sd_fraction`` of the radius; the edge width
    is then judged against ``max_edge_width_px`` only (while the bubble moved by less
    than that width since the last frame; else the plain limit: motion blur,
    ``_MovieTracker._motion_blur_check``) and b is the corrected outline's.
7. Ellipse (:func:`fit_ellipse_robust`): direct least squares (Fitzgibbon; Halir & Flusser),
   points farther than ``max(3 robust sigma, 0.5 px)`` dropped and the fit repeated.
7b. Blur bias of the axes (:func:`correct_edge_blur`, ``correct_edge_blur``): a blurred
    edge's half level lies ``s^2 kappa / 2`` inside a curved outline (s from the edge
    width of step 6, kappa the ellipse's curvature) and, where the rim is sampled close
    to the edge, outside it by the background's tail on the rim samples
    (:func:`rim_sample_bias`); the reported axes, AR and angle are those of the points
    moved back. The outline measures (A, P, R_eff) keep the raw points.
8. Outline measures (:func:`outline_area_perimeter`): the polar curve r(theta) about the
   ellipse centre, gaps (needle, rejected rays) interpolated, smoothed by keeping its first
   ``n_harmonics`` Fourier harmonics (at most n_rays / 4); ``A = 1/2 int r^2``,
   ``P = int sqrt(r^2 + r'^2)`` on the series. The jitter of the points about that smooth
   curve is the outline's own consistency check. A run of points off the series (a tip,
   a cusp), or a series that misses what neighbouring points agree on (its jitter over
   4 x their own, :func:`_neighbour_deviation`: a thin lens), makes A and P those of the
   curve through the points instead, its perimeter corrected for the edge noise, its
   gaps bridged along its own direction where they turn by at most 60 deg.
8b. Tips (:func:`deblurred_outline`, ``deblur_tips``): an outline through its points (a
    tip) is replaced, for A and P, by the outline whose blurred image (a forward model:
    4 x 4 sub-pixel fill, the frame's blur sd) crosses half contrast at the measured
    points, so that the blur no longer rounds the tips off. The model runs about the
    tips only: stretches whose curvature over +-2 blur sd, times the blur sd, exceeds
    ``tip_curvature_blur``; elsewhere (a fold of a rough outline, a gently curved flank)
    the outline moves out by ``sd^2 kappa / 2``.
9. Clipped outlines (:func:`fit_clipped`): when rays leave the frame, A and P come from a
   model of the visible arcs, an ellipse where the arcs constrain it (its AR standard
   deviation, from the linearised covariance of the geometric fit, at most
   ``max_clipped_ar_sd``, and the ellipse good by step 10), a circle otherwise; the
   standard deviation of R_eff is stated (``r_eff_sd_mm``; at most
   ``max_clipped_r_eff_sd_fraction`` of R_eff, else ``unsure``). Down to
   ``min_visible_fraction`` of the model's perimeter inside the frame. Unclipped, the
   stretch the ellipse bridges (needle, occluder) enters the stated sd; where by arc
   length (:func:`bridged_share`) it is at least twice its share of the rays (a short
   visible arc, an ellipse running along the needle), the excess carries the ellipse's block-jackknife
   R_eff sd, with the same ``max_clipped_r_eff_sd_fraction`` bound.
10. Judgement (:func:`judge_outline`, :func:`judge_ellipse`). Two separate questions:
    - the outline is reliable when the edge was found on at least ``min_coverage`` of the
      rays that could see it, the rim contrast is at least ``min_rim_contrast``, the edge
      width is below ``min(max_edge_width_px, max_edge_width_fraction b)`` (motion blur),
      b >= ``min_semi_minor_px``, and the jitter about the smoothed outline is below
      ``max(max_jitter_noise x edge noise, max_jitter_fraction x radius)``. A, P and
      R_eff stand whenever it is.
    - the ellipse is good when its RMS residual is below ``max(max_ellipse_residual_noise
      x edge noise, max_ellipse_residual_fraction x radius)``: only then do the axes, AR
      and angle stand. Rough, lobed and penny-shaped outlines keep their R_eff.
    - an unclipped outline whose own R_eff sd (1 sigma, the sum of step 9's terms and
      step 6b's offset sd) exceeds ``max_unclipped_r_eff_sd_fraction`` of R_eff cannot
      claim the p95 goal (1.5 %) and is unsure (:func:`_r_eff_sd_gate`; an interlaced
      onset frame, one field without the bubble yet, states ~12 %); the frame stays a
      detection (the onset does not move) and the tracking does not use it.
    The ``measures`` column says which stand: ``outline+ellipse``, ``outline``,
    ``ellipse`` (clipped, ellipse model), ``circle`` (clipped, circle model) or ``none``.
11. Cheap path, robust path (:class:`_MovieTracker`): a frame is first measured in a band
    (``max(4 px, 0.06 a, 2 x last growth)``) around the previous frame's smoothed outline
    grown by the last growth step (in proportion to the radius about an outline with
    tips), with one level pass; where the band ends inside the lens (:func:`beyond_band`)
    the outline ran past it and the measure does not stand. Only if that outline is not
    reliable is the frame measured again on the robust path (rays over the full radius
    from the tracked centre, then from the blob detector's, then, with no tracked outline
    yet and the edge found from the blob's centre on fewer than ``min_coverage`` of the
    rays, from the centre of the dark regions about the blob (:func:`_blob_hull`: a thick
    ring the bright centre and the needle cut into arcs); two level passes). Of the
    results, a measure of the tracked bubble (not fallen in area) comes first, then
    evidence that it is there, clipped (step 13), then the more reliable outline: a blob
    inside the dark crescent of a bubble larger than the frame loses to the tracked arcs.
12. Quality: ``ok`` (reliable outline), ``clipped`` (outline leaves the frame: A, P from
    the arc model), ``unsure`` (an outline or blob is there, but it is not reliable: its
    measures are left empty rather than wrong), ``no_bubble`` (before the onset), ``lost``
    (after the onset, nothing found), ``collapsed`` (from the collapse on), ``rebound``
    (step 13b). ``detected`` is 1 for ok, clipped, unsure and rebound.
12b. Frames unsure only by their edge width (``_MovieTracker._take_back``): the plain
    limit ``max_edge_width_fraction`` b stands in for motion blur, which a small bubble's
    static blur also exceeds. Such frames are held (tracking never uses them) until the
    movie's blur is known from its good frames: their edge width W against their growth
    g a frame, ``W^2 = W0^2 + (1.349^2 / 12) e^2 g^2`` (a Gaussian edge of static width W0
    smeared by e g, e the exposure's fraction of the frame interval, bounded above by two
    standard errors). A held frame is measured after all when its smear ``e g`` is within
    W0 (the motion-blur check's bound), its width within that of W0 so smeared, the
    static blur's bias ``(W0 / 1.349 b)^2`` within ``max_clipped_r_eff_sd_fraction``,
    and it lies between its good neighbours (size, centre, rim contrast).
12c. First frames below the size floor: a frame before the bubble's first good frame that
    is unsure only by ``min_semi_minor_px``, but whose static blur's bias ``(s / b)^2`` (s
    the blur sd measured in the frame: the fitted profile's, else the edge width / 1.349)
    is within ``max_clipped_r_eff_sd_fraction``, is held and judged as step 12b's frames
    are: measured once the movie's blur is known when its smear, its width, the bias
    ``(W0 / 1.349 b)^2`` of the movie's static width W0 (the frame's own width
    underestimates a thin rim's blur) and its place before the next good frame (size,
    centre, rim contrast) say it is the bubble growing. The tracking never uses such
    frames (a tiny outline as the prior made the next frame's growth a size jump); a new
    detection run (a speck that vanishes, one elsewhere) drops them.
12d. First frames below the size floor by an image-model fit (``fit_small_bubbles``, off by default;
    :func:`fit_small_bubble`, :meth:`_MovieTracker._fit_first_frames`): a frame before
    the first good frame unsure by ``min_semi_minor_px`` (whatever its other reasons) keeps
    a patch of its pixels; at the first good frame a model (a dark-rimmed ellipse with a
    bright interior, times the needle's transmission, blurred by a fitted Gaussian PSF,
    over the needle so blurred) is fitted to them by least squares. Taken (``method``
    ``image-fit``, R_eff only) when the model fitted to the good frame agrees with its
    outline measure, its own R_eff sd (Jacobian x the larger of the measured noise and
    the residual, x the noise's correlation) is within ``max_clipped_r_eff_sd_fraction``,
    and it lies before the good frame (size, centre, rim contrast). The tracking never
    uses it; the onset does not move.
13. Onset: the first detected frame that starts a run of ``n_confirm`` detected frames in
    one place (each centre within the sum of the radii + 3 px of the last) holding a good
    frame (a drifting gel particle's unsure blob is no onset), or the sample's
    ``onset_frame`` override. Collapse is the bubble vanishing or breaking up:
    a frame is "gone" when it has no outline, when its outline is lost (coverage, jitter,
    edge points on less than ``min_coverage`` of its ellipse),
    or when its area or rim contrast falls below ``collapse_area_fraction`` /
    ``collapse_contrast_fraction`` of the last good frames'. The collapse is, in a run of
    ``n_confirm`` gone frames, its first frame without an outline of the bubble (none, a
    lost one, a remnant's, or one whose rim contrast is under ``rim_noise_k`` x the noise
    beside the rim, this frame's or the good frames': the gel's noise), else the run's
    first frame; or the first of ``max_unsure_run`` frames without a
    reliable outline (or the ``end_frame`` override); from it on, nothing is reported (a
    run of non-elliptic frames is reliable and never counts, nor do the frames before
    the first good one that show an outline: a bubble still too small to measure). The growth window is
    [onset, collapse).
    A bubble running past the frame that cannot be measured (under
    ``min_visible_fraction`` inside, an uncertain arc model) is present, never gone, on
    evidence a remnant does not give: its arcs (an outline the frame clips, not lost,
    area and rim contrast the tracked bubble's, no size jump, running past the border
    where the tracked outline did; the search then follows them), else its rim still
    reaching the frame border where the tracked outline left it (:func:`find_border_edges`,
    followed frame to frame). The area reference is then the larger of the good frames'
    and the last such arcs'. A measured outline whose area fell is a remnant unless the
    bubble was already shrinking and it is a good ellipse concentric with it (a collapse
    in view). An ellipse below ``collapse_area_fraction`` of the bubble's area that is not
    such a concentric shrink (e.g. a crack network the border clips) is a remnant: the
    collapse starts there.
13b. Rebound (``measure_rebounds``): after the collapse, a run of ``n_confirm`` frames with
    a reliable outline that is a good ellipse (or a clipped arc model that stands), centred
    within the radius of the bubble before the collapse, with at least
    ``collapse_contrast_fraction`` of its rim contrast and no size jump, is the bubble
    re-growing (a laser bubble's rebound): its frames are measured, ``quality`` ``rebound``,
    outside the growth window; crack and crumpled remnants are no ellipse.
14. A :class:`cavrheo.video.MovieError` raised by the frame iterable becomes ``ok=False``
    with the error (file, frame reached) as the reason, never an exception.

Pixel coordinates: x = column, y = row, pixel centres at integers (as ``cavrheo.synth.scene``),
in the full frame (a ``roi_px`` crop is shifted back); millimetres are pixels x
``um_per_px`` / 1000 from the same origin (the top-left pixel centre). Time is capture
slot / ``fps`` (the capture rate, not the container's): the slot is the frame index,
unless the frames' stamps show dropped frames (:func:`cavrheo.video.capture_slots`).
"""

from __future__ import annotations

import functools
import inspect
import math
import os
import tempfile
import threading
import warnings
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy import ndimage
from scipy.special import ellipe, ndtr, ndtri

from cavrheo.contract import FRAME_COLUMNS
from cavrheo.framestore import FrameOutlines, FrameRows
from cavrheo.robust import MAD_TO_SD
from cavrheo.transfer import Transfer, check_transfer, grey_table, parse_transfer
from cavrheo.units import m_to_mm, um_to_m
from cavrheo.video import MovieError, is_prefetched, prefetched

EXTRA_COLUMNS = (
    "clipped",
    "quality",
    "fit_residual_px",
    "method",
    "measures",
    "visible_fraction",
    "edge_noise_px",
    "r_eff_sd_mm",
)
QUALITIES = ("ok", "clipped", "unsure", "no_bubble", "lost", "collapsed", "rebound")
MEASURES = ("outline+ellipse", "outline", "ellipse", "circle", "none")


@dataclass(frozen=True)
class SegmentOptions:
    """Every threshold of the segmenter (config.yaml ``segment:``; units in the names).

    Build it from the config with :meth:`from_mapping`; the defaults are the config's.
    """

    n_background: int = 10  # pre-roll frames averaged into the background
    n_confirm: int = 3  # consecutive frames that confirm an onset or a collapse
    n_qc_frames: int = 4  # frames kept for QC drawings
    onset_contrast: float = 0.02  # least darkening (fraction of background) seen as bubble
    onset_noise_k: float = 6.0  # ... and at least this x the frame's noise (onset detector)
    needle_contrast: float = 0.25  # needle: darker than (1 - this) x flat illumination
    needle_margin_px: float = 2.0  # dilation of the needle mask
    min_light_fraction: float = 0.25  # background below this x its median: unlit, masked
    min_rays: int = 96  # fewest rays (resolves roughness modes up to n/4 = 24)
    max_rays: int = 128  # most rays
    ray_spacing_px: float = 1.5  # arc length between rays on the expected outline
    sample_step_px: float = 1.0  # spacing of the samples along a ray
    n_harmonics: int = 24  # Fourier harmonics of r(theta) kept for A and P
    min_rim_contrast: float = 0.02  # 1 - rim/background below which there is no lens
    rim_noise_k: float = 4.0  # ... nor below this x the ray samples' noise outside the edge
    min_coverage: float = 0.5  # fraction of the rays that could see the edge and did
    max_edge_width_px: float = 4.0  # 25-75 % edge width above which the edge is blurred
    max_edge_width_fraction: float = 0.10  # ... or above this fraction of b
    min_semi_minor_px: float = 9.0  # smaller bubbles: rim too thin to sample
    max_jitter_noise: float = 4.0  # outline jitter / edge noise that is still an outline
    max_jitter_fraction: float = 0.02  # ... or jitter / radius
    max_ellipse_residual_noise: float = 3.0  # ellipse residual / edge noise for a good ellipse
    max_ellipse_residual_fraction: float = 0.03  # ... or residual / radius
    min_visible_fraction: float = 0.3  # smallest part of the outline inside the frame
    max_clipped_ar_sd: float = 0.02  # AR sd of a clipped ellipse fit; above: circle model
    max_clipped_r_eff_sd_fraction: float = 0.01  # R_eff sd / R_eff of a clipped frame, at most
    max_unclipped_r_eff_sd_fraction: float = 0.015  # ... of an unclipped frame, at most (10)
    collapse_area_fraction: float = 0.5  # area below this x recent area: bubble gone
    collapse_contrast_fraction: float = 0.5  # rim contrast below this x recent: gone
    max_unsure_run: int = 12  # frames without a reliable outline that end the growth
    correct_edge_blur: bool = True  # remove the blur's bias from the axes / AR (step 7b)
    measure_rebounds: bool = True  # measure a bubble re-growing after the collapse (13b)
    fit_edge_profile: bool = True  # place a small bubble's edge by its fitted profile (6b)
    rim_flat_fraction: float = 0.05  # rim rise (x contrast) 1.5 blur sd deeper: not flat
    deblur_tips: bool = True  # A, P of a tipped outline from its deblurred outline (8b)
    fit_small_bubbles: bool = False  # first frames under min_semi_minor_px by an image fit (12d)
    tip_curvature_blur: float = 0.2  # kappa x blur sd above which 8b models a tip
    # dark field: the bubble brighter than the gel (frames inverted); "auto": decided
    # from the movie (_PolarityProbe)
    bright_bubble: bool | str = False  # or "auto": _PolarityProbe decides
    polarity_min_fill: float = 0.4  # auto: a growing region's filled area / its box, least
    polarity_max_aspect: float = 4.0  # auto: ... and its box's length / width, at most
    # front light (step 14): a ring brighter than the gel outside the found edge says the
    # edge found is a bright rim's inner one; looked for out to this x R (0: no check)
    front_rim_reach: float = 0.3
    transfer: str = "auto"  # grey level -> light where the edge is placed (cavrheo.transfer)
    fading_rim: bool = True  # half level from the rim extrapolated to the edge (step 4)

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "transfer", check_transfer(self.transfer))
        except ValueError as err:
            raise ValueError(f"segment option transfer: {err}") from None
        if self.bright_bubble not in (True, False, "auto"):
            raise ValueError(f"segment option bright_bubble must be true, false or auto, got "
                             f"{self.bright_bubble!r}")  # fmt: skip
        if self.bright_bubble != "auto":
            object.__setattr__(self, "bright_bubble", bool(self.bright_bubble))
        for f in fields(self):
            if f.name == "transfer":
                continue
            value = getattr(self, f.name)
            if f.name == "bright_bubble":
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"segment option {f.name} must be a number >= 0, got {value!r}")
        if self.n_background < 1 or self.n_confirm < 1 or self.max_unsure_run < 1:
            raise ValueError("n_background, n_confirm and max_unsure_run must be >= 1")
        if not 8 <= self.min_rays <= self.max_rays:
            raise ValueError("need 8 <= min_rays <= max_rays")
        if self.sample_step_px <= 0 or self.ray_spacing_px <= 0:
            raise ValueError("sample_step_px and ray_spacing_px must be > 0")

    @classmethod
    def from_mapping(cls, mapping: Mapping | None = None, **overrides) -> SegmentOptions:
        """Options from a config mapping (unknown keys are an error), then ``overrides``."""
        values = {**dict(mapping or {}), **overrides}
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown segment option(s): {', '.join(unknown)}")
        defaults = cls()  # once: each construction validates every field
        types = {f.name: type(getattr(defaults, f.name)) for f in fields(cls)}
        types["bright_bubble"] = lambda v: v  # true, false or "auto" (checked)
        return cls(**{k: types[k](v) for k, v in values.items()})


def onset_step(shape: tuple[int, ...]) -> int:
    """Subsampling of the onset / re-acquisition detector: ~90 samples across the short
    side (4 at 640x360, 12 at 1920x1080), so its cost does not grow with the frame."""
    return max(2, int(round(min(shape[:2]) / 90)))


_BORDER_PX = 1.5  # edge points closer than this to the frame border are not fitted


@functools.lru_cache(maxsize=64)
def _angle_grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` equal angles over a turn (``linspace(0, 2 pi, n, endpoint=False)``), their
    cosines and sines; computed once per ``n`` (read-only)."""
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    out = (t, np.cos(t), np.sin(t))
    for a in out:
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=64)
def _periodic_grid(n: int) -> np.ndarray | None:
    """The abscissae ``np.interp(x, _angle_grid(n)[0], fp, period=2 pi)`` builds (the grid
    normalised, sorted and padded by one period each side; read-only), or None when its
    sort is not the identity (then the caller calls np.interp)."""
    period = 2 * math.pi
    xp = _angle_grid(n)[0] % period
    if not np.array_equal(np.argsort(xp), np.arange(n)):
        return None
    out = np.concatenate((xp[-1:] - period, xp, xp[0:1] + period))
    out.flags.writeable = False
    return out


def _interp_on_grid(x: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(x, _angle_grid(len(fp))[0], fp, period=2 pi)``, the same call of
    numpy's compiled interpolation without re-normalising and sorting the grid each time
    (it is sorted in [0, 2 pi): the sort leaves fp in place)."""
    fp = np.asarray(fp)
    xp = _periodic_grid(len(fp)) if fp.ndim == 1 and fp.dtype == np.float64 else None
    if xp is None:
        return np.interp(x, _angle_grid(len(fp))[0], fp, period=2 * math.pi)
    x = np.asarray(x, dtype=np.float64) % (2 * math.pi)
    return np.interp(x, xp, np.concatenate((fp[-1:], fp, fp[0:1])))


def _polygon_perimeter(x: np.ndarray, y: np.ndarray) -> float:
    """Perimeter of the closed polygon through (x, y)."""
    return float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())


def _polygon_area(x: np.ndarray, y: np.ndarray) -> float:
    """Area of the closed polygon through the vertices ``(x, y)`` in order (shoelace), px^2."""
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _gradient(f: np.ndarray) -> np.ndarray:
    """``np.gradient(f)`` of a 1-D array (unit spacing, first-order ends), the same
    arithmetic without its per-call overhead."""
    g = np.empty_like(f)
    g[1:-1] = (f[2:] - f[:-2]) / 2.0
    g[0] = f[1] - f[0]
    g[-1] = f[-1] - f[-2]
    return g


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

    def perimeter_samples(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` points at equal steps of the ellipse's parameter, and the arc length each
        stands for: ``x, y, ds`` (px). Sums over ``ds`` weigh by perimeter, not angle."""
        _, cos_t, sin_t = _angle_grid(n)
        th = math.radians(self.angle_deg)
        u, v = self.a_px * cos_t, self.b_px * sin_t
        x = self.cx_px + u * math.cos(th) - v * math.sin(th)
        y = self.cy_px + u * math.sin(th) + v * math.cos(th)
        return x, y, np.hypot(_gradient(x), _gradient(y))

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
    """Direct least-squares ellipse fit (Fitzgibbon 1999): ``cv2.fitEllipseDirect``.

    The points are centred before the float32 conversion OpenCV needs. It replaced a numpy
    Halir-Flusser implementation of the same criterion: equal R_eff and AR to 1e-6
    relative on full and partial arcs, 20x faster (benchmarks/bench_vision_fits.py).

    Parameters
    ----------
    points_xy : (N, 2) float array
        Boundary points (x, y), px; N >= 6.

    Returns
    -------
    EllipseFit or None
        None when the points do not determine an ellipse.
    """
    return _fit_ellipse_direct(points_xy)[0]


def _fit_ellipse_direct(points_xy: np.ndarray) -> tuple[EllipseFit | None, np.ndarray | None]:
    """:func:`fit_ellipse_direct` and the points' Sampson distances to its conic (None
    without a fit): :func:`fit_ellipse_robust` needs them too."""
    points_xy = np.asarray(points_xy, dtype=np.float64)
    if points_xy.ndim != 2 or points_xy.shape[1] != 2:
        raise ValueError(f"points_xy must have shape (N, 2), got {points_xy.shape}")
    if len(points_xy) < 6:
        return None, None
    mean = np.add.reduce(points_xy, axis=0) / len(points_xy)  # = points_xy.mean(axis=0)
    try:
        (ux, uy), (w, h), angle = cv2.fitEllipseDirect((points_xy - mean).astype(np.float32))
    except cv2.error:
        return None, None
    if not (all(math.isfinite(v) for v in (ux, uy, w, h, angle)) and min(w, h) > 0):
        return None, None
    a, b = max(w, h) / 2, min(w, h) / 2
    theta = math.radians(angle if w >= h else angle + 90.0)
    cx, cy = ux + mean[0], uy + mean[1]
    conic = _ellipse_conic(cx, cy, a, b, theta)
    if a > 1e7:
        return None, None
    residual = sampson_distance(conic, points_xy)
    return EllipseFit(
        cx_px=float(cx),
        cy_px=float(cy),
        a_px=float(a),
        b_px=float(b),
        angle_deg=(math.degrees(theta) + 90.0) % 180.0 - 90.0,
        residual_px=_rms(residual),
        n_points=len(points_xy),
        conic=tuple(map(float, conic)),
    ), residual


def _ellipse_conic(cx: float, cy: float, a: float, b: float, theta: float) -> tuple:
    """``(A, B, C, D, E, F)`` of the ellipse (centre, semi-axes, major axis at theta rad)."""
    sn, cs = math.sin(theta), math.cos(theta)
    ca = (a * sn) ** 2 + (b * cs) ** 2
    cb = 2 * (b * b - a * a) * sn * cs
    cc = (a * cs) ** 2 + (b * sn) ** 2
    return (
        float(ca),
        float(cb),
        float(cc),
        float(-2 * ca * cx - cb * cy),
        float(-cb * cx - 2 * cc * cy),
        float(ca * cx * cx + cb * cx * cy + cc * cy * cy - (a * b) ** 2),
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
    fit, dist = _fit_ellipse_direct(points_xy)  # dist: sampson_distance(fit.conic, points)
    if fit is None:
        return None, inliers
    if np.asarray(points_xy).dtype != np.float64:  # the fit's distances are on float64 points
        dist = sampson_distance(fit.conic, points_xy)
    sigma = MAD_TO_SD * _median(dist)
    inliers = dist <= max(n_sigma * sigma, floor_px)
    if inliers.sum() < len(points_xy) and inliers.sum() >= 6:
        refit = fit_ellipse_direct(points_xy[inliers])
        if refit is not None:
            fit = refit
    return fit, inliers


def _phi_cdf(x: np.ndarray) -> np.ndarray:
    return ndtr(x)


def rim_sample_bias(sigma_px: float, depth_px: np.ndarray, step_px: float) -> float:
    """Fraction of the rim-to-background contrast by which the rim samples of
    :func:`find_edge` read too bright: the background's blurred tail reaching a sample
    ``depth_px`` inside the edge (the sample index rounded, so the depth is spread over
    one ``step_px``), ``E[Phi(-(d + u) / s)]`` for u uniform over the step, averaged over
    the rays. Matters only where the rim is sampled within ~3 s of the edge (small bubbles).
    """
    h = 0.5 * step_px
    d = np.asarray(depth_px, dtype=np.float64)
    if float(d.min()) - h > 3.5 * sigma_px:  # < 2e-4 of the contrast: < 3e-4 s of shift
        return 0.0
    if float(d.max()) == float(d.min()):
        d = d[:1]

    def g(x):  # an antiderivative of Phi
        return x * _phi_cdf(x) + np.exp(-0.5 * x * x) / math.sqrt(2 * math.pi)

    if h <= 0:
        return float(np.mean(_phi_cdf(-d / sigma_px)))
    return float(np.mean(sigma_px / (2 * h) * (g(-(d - h) / sigma_px) - g(-(d + h) / sigma_px))))


def correct_edge_blur(
    fit: EllipseFit, points_xy: np.ndarray, *, sigma_px: float, level_bias: float
) -> EllipseFit:
    """The ellipse of the edge points with the blur's bias on their position removed.

    A step blurred by a Gaussian of sd ``s`` (optics, pixel, bilinear sampling: the edge
    width measured in the same frame, ``s = width_25-75 / 1.349``) crosses its half level
    not on the outline but ``s^2 kappa / 2`` inside it (kappa the local curvature): more at
    the ends of the major axis (``a / b^2``) than of the minor (``b / a^2``), so the raw
    fit's AR is low by ``~ (s^2 / 2) (1 / b^2 - 1 / a^2)``, a bias that fades as the bubble
    grows and so moves an AR minimum earlier. And where the rim is sampled close to the
    edge, its level reads ``level_bias`` of the contrast too bright (:func:`rim_sample_bias`)
    and the half level lies ``s Phi^-1(1/2 + level_bias / 2)`` outside the edge. Each point
    is moved along the fitted ellipse's normal by both, with the ellipse's curvature at
    it, and the axes refitted to first order (centre and angle kept). Returns ``fit``
    unchanged when the correction cannot be made.
    """
    if not (math.isfinite(sigma_px) and sigma_px > 0 and len(points_xy) >= 6):
        return fit
    a, b = fit.a_px, fit.b_px
    ct, st, speed, kappa = _ellipse_at(fit, points_xy[:, 0], points_xy[:, 1])
    shift = 0.5 * sigma_px**2 * kappa - sigma_px * float(ndtri(0.5 + 0.5 * level_bias))
    # The points moved out by ``shift`` along the normal, fitted to first order: a change
    # (da, db) of the axes moves the point at t by (b cos^2 t da + a sin^2 t db) / speed
    # along the normal (centre and angle stay: the shift is symmetric about both axes);
    # least squares over the points, 2 x 2 normal equations. Same as refitting the moved
    # points to 1e-5 in AR at a tenth of the cost.
    ja, jb = b * ct * ct / speed, a * st * st / speed
    saa, sab, sbb = float(ja @ ja), float(ja @ jb), float(jb @ jb)
    det = saa * sbb - sab * sab
    if not det > 1e-9 * saa * sbb:
        return fit
    ra, rb = float(ja @ shift), float(jb @ shift)
    a_new, b_new = a + (sbb * ra - sab * rb) / det, b + (saa * rb - sab * ra) / det
    if not (a_new > 0 and b_new > 0):
        return fit
    angle = fit.angle_deg if a_new >= b_new else (fit.angle_deg + 180.0) % 180.0 - 90.0
    a_new, b_new = max(a_new, b_new), min(a_new, b_new)
    conic = _ellipse_conic(fit.cx_px, fit.cy_px, a_new, b_new, math.radians(angle))
    # (the fields in order: dataclasses.replace's introspection costs more than the fit)
    return EllipseFit(fit.cx_px, fit.cy_px, a_new, b_new, angle, fit.residual_px, fit.n_points,
                      conic)  # fmt: skip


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
    small_mask : (h, w) bool or None
        Needle and unlit pixels on ``small`` (left out of the onset detector: the ratio
        of two dark values is noise).
    """

    image: np.ndarray
    needle_mask: np.ndarray
    small: np.ndarray
    n_frames: int
    small_mask: np.ndarray | None = None

    @functools.cached_property
    def small_divisor(self) -> np.ndarray:
        """``max(small, 1)``: the divisor of a decimated frame's ratio (computed once)."""
        return np.maximum(self.small, 1.0)


def build_background(
    mean_image: np.ndarray,
    *,
    n_frames: int = 1,
    needle_contrast: float = 0.25,
    needle_margin_px: float = 2.0,
    min_light_fraction: float = 0.25,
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
    min_light_fraction : float
        Pixels darker than this fraction of the median background (an opaque occluder)
        join the mask: no edge can be seen there.
    """
    image = np.asarray(mean_image, dtype=np.float32)
    if image.ndim != 2 or min(image.shape) < 8:
        raise ValueError(
            f"frames of {'x'.join(map(str, image.shape[::-1]))} px are too small to hold a "
            "bubble (at least 8x8 px needed)"
        )
    step = onset_step(image.shape)
    small = np.ascontiguousarray(image[::step, ::step])
    flat_small, dark_small = _dark_small(small, needle_contrast)
    r = int(math.ceil(needle_margin_px))
    needle_mask = image < min_light_fraction * _np_median(small)  # unlit
    if dark_small.any():
        # Full-resolution comparison only around the dark region found subsampled.
        rows, cols = np.nonzero(dark_small)
        pad = 2 * step + r + 2
        y0, y1 = max(0, rows.min() * step - pad), min(image.shape[0], rows.max() * step + pad)
        x0, x1 = max(0, cols.min() * step - pad), min(image.shape[1], cols.max() * step + pad)
        flat = _upsampled_columns(flat_small, image.shape, x0, x1)
        mask = (image[y0:y1, x0:x1] < (1.0 - needle_contrast) * flat[y0:y1]).astype(np.uint8)
        if r > 0:
            disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
            mask = cv2.dilate(mask, disk)
        needle_mask[y0:y1, x0:x1] |= mask.view(bool)  # mask holds 0 and 1 only
    return BackgroundModel(
        image=image, needle_mask=needle_mask, small=small, n_frames=int(n_frames),
        small_mask=_small_mask(small, dark_small),
    )  # fmt: skip


# Step 1b: how far (px) from the last frame's needle offset the next is searched first.
_NEEDLE_NEAR_PX = 4.0
# The pre-roll's frames are summed over blocks of rows whose float32 sum is this large
# (bytes: with the frames' rows it stays in a core's L2 cache).
_SUM_BLOCK_BYTES = 1 << 18


@dataclass(frozen=True)
class NeedleProfiles:
    """Step 1b: profiles across the needle bar of the background, to follow the camera.

    ``x_px``, ``y_px`` (K, M): sample positions on K stations along the bar, M samples
    ``step_px`` apart along its unit normal (``nx``, ``ny``), reaching ``reach_px``
    beyond either side of the bar; ``ref`` the background there.
    """

    x_px: np.ndarray
    y_px: np.ndarray
    ref: np.ndarray
    nx: float
    ny: float
    step_px: float
    reach_px: float


def needle_profiles(model: BackgroundModel, reach_px: float) -> NeedleProfiles | None:
    """Profiles across the largest elongated region of the needle mask (None: no bar).

    The bar's axis is the principal axis of its pixels; 12 stations between the 5th and
    95th percentiles of its length, ``reach_px`` beyond its edges each side."""
    mask = model.needle_mask.view(np.uint8)
    # The components of the mask's bounding box (cv2.boundingRect: of its nonzero
    # pixels) are the whole frame's: a full 1080p frame's labels cost ~12 ms.
    x0, y0, bw, bh = cv2.boundingRect(mask)
    if bw == 0 or bh == 0:
        return None
    n, labels, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask[y0 : y0 + bh, x0 : x0 + bw]), connectivity=8
    )
    if n < 2:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    ys, xs = np.nonzero(labels == k)
    xs, ys = xs + x0, ys + y0
    if xs.size < 50:
        return None
    mx, my = xs.mean(), ys.mean()
    dx, dy = xs - mx, ys - my  # once (the same values each time)
    evals, evecs = np.linalg.eigh(np.cov(np.stack([dx, dy])))
    ux, uy = evecs[:, 1]
    along = dx * ux + dy * uy
    across = -dx * uy + dy * ux
    lo, hi = np.percentile(along, [5, 95])
    half = float(np.percentile(np.abs(across), 98))
    if hi - lo < 4 * (2 * half + 1):  # not a bar
        return None
    step = 0.5
    t = np.arange(-(half + reach_px), half + reach_px + step / 2, step)
    a = np.linspace(lo, hi, 12)
    x = (mx + a[:, None] * ux - t[None, :] * uy).astype(np.float32)
    y = (my + a[:, None] * uy + t[None, :] * ux).astype(np.float32)
    h, w = mask.shape
    keep = ((x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)).all(axis=1)
    if keep.sum() < 4:
        return None
    x, y = x[keep], y[keep]
    return NeedleProfiles(x, y, _bilinear(model.image, x, y), float(-uy), float(ux), step,
                          float(reach_px))  # fmt: skip


def needle_offset(
    frame: np.ndarray, prof: NeedleProfiles, avoid=None, near_px: float | None = None
) -> float:
    """Displacement (px, along the bar's normal) of the needle in ``frame`` against the
    background: per station the shift minimising the squared difference of its profile
    (gain-normalised) against the background's, refined by a parabola; the median over
    the stations that match best (half of them). ``avoid`` (x, y, r px): the tracked
    bubble; stations that come within r + ``reach_px`` of its centre are left out (0
    when fewer than 3 remain: no evidence). ``near_px`` (the last frame's offset): the
    shifts within ``_NEEDLE_NEAR_PX`` of it are searched first, all of them when a
    station's minimum lies on that window's edge (the same minimum as the full search
    whenever it lies inside the window; a seventh of the CPU)."""
    x_px, y_px, ref = prof.x_px, prof.y_px, prof.ref
    far = None
    if avoid is not None:
        ax, ay, ar = avoid
        far = (np.hypot(x_px - ax, y_px - ay) > ar + prof.reach_px).all(axis=1)
        if far.sum() < 3:
            return 0.0
        if far.all():
            far = None  # every station: the whole arrays, as without a bubble
        else:
            x_px, y_px, ref = x_px[far], y_px[far], ref[far]
    vals = _bilinear(frame, x_px, y_px)
    vals = vals * (_ref_median(prof, far) / max(_np_median(vals), 1.0))  # np.median's arithmetic
    j_max = int(prof.reach_px / prof.step_px) - 1
    m = ref.shape[1]
    core = ref[:, j_max : m - j_max]
    windows = _windows(vals, core.shape[1])
    n_shifts = windows.shape[1]  # 2 j_max + 1
    lo, hi = 0, n_shifts
    if near_px is not None and math.isfinite(near_px):
        c = int(round(near_px / prof.step_px)) + j_max
        w = int(math.ceil(_NEEDLE_NEAR_PX / prof.step_px))
        lo, hi = max(0, c - w), min(n_shifts, c + w + 1)
        if hi - lo < 3:
            lo, hi = 0, n_shifts

    def mean_sq_diff(lo: int, hi: int) -> np.ndarray:  # (stations, shifts lo..hi-1)
        diff = windows[:, lo:hi] - core[:, None, :]
        return np.einsum("ksm,ksm->ks", diff, diff) / core.shape[1]

    ssd = mean_sq_diff(lo, hi)
    if not math.isfinite(float(ssd.sum())):
        return math.nan  # a NaN sample (float frames): no evidence, the mask stays
    # The few stations' minima, parabolas and medians in Python floats (numpy's per-call
    # overhead dominates on 12 x 17 values; float64 here, the float32 ssd's values).
    table = ssd.tolist()
    local = [row.index(min(row)) for row in table]
    if (lo > 0 and 0 in local) or (hi < n_shifts and hi - lo - 1 in local):
        lo = 0  # a minimum on the window's edge: search every shift
        table = mean_sq_diff(0, n_shifts).tolist()
        local = [row.index(min(row)) for row in table]
    shifts, at_min = [], []
    for row, j in zip(table, local, strict=True):
        best, frac = j + lo, 0.0
        if 0 < best < n_shifts - 1:  # a parabola through the minimum and its neighbours
            s0, s1, s2 = row[j - 1], row[j], row[j + 1]
            den = s0 - 2.0 * s1 + s2
            if den > 0:
                frac = 0.5 * (s0 - s2) / den
        shifts.append((best - j_max + frac) * prof.step_px)
        at_min.append(row[j])
    limit = _list_median(at_min)
    return _list_median([s for s, a in zip(shifts, at_min, strict=True) if a <= limit])


def _list_median(values: list[float]) -> float:
    """np.median of a few finite floats (the mean of the two middle ones), by sorting."""
    v = sorted(values)
    k = len(v) // 2
    return v[k] if len(v) % 2 else (v[k - 1] + v[k]) / 2.0


def _ref_median(prof: NeedleProfiles, far: np.ndarray | None) -> float:
    """``_np_median(prof.ref[far])`` (all stations for None), computed once per set of
    stations: the background's profiles do not change."""
    key = None if far is None else far.tobytes()
    cache = prof.__dict__.setdefault("_median_cache", {})  # frozen: not via setattr
    if key not in cache:
        cache[key] = _np_median(prof.ref if far is None else prof.ref[far])
    return cache[key]


def _windows(vals: np.ndarray, width: int) -> np.ndarray:
    """``sliding_window_view(vals, width, axis=1)`` of a C-contiguous 2-D array (the same
    read-only view, without its per-call overhead)."""
    k, m = vals.shape
    s0, s1 = vals.strides
    view = np.ndarray((k, m - width + 1, width), dtype=vals.dtype, buffer=vals,
                      strides=(s0, s1, s1))  # fmt: skip
    view.flags.writeable = False
    return view


def followed_needle(
    model: BackgroundModel, prof: NeedleProfiles, offset_px: float
) -> BackgroundModel:
    """``model`` with its needle mask moved by ``offset_px`` along the bar's normal (whole
    pixels; the frame border replicated)."""
    dx, dy = round(offset_px * prof.nx), round(offset_px * prof.ny)
    moved = cv2.warpAffine(model.needle_mask.view(np.uint8), np.float32([[1, 0, dx], [0, 1, dy]]),
                           model.needle_mask.shape[::-1], flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return replace(model, needle_mask=moved.view(bool))


def _upsampled_columns(small: np.ndarray, shape: tuple[int, int], x0: int, x1: int) -> np.ndarray:
    """Columns ``x0:x1`` of ``cv2.resize(small, (shape[1], shape[0]), INTER_LINEAR)``
    without the whole frame: the resize is separable, so the rows are resized to the full
    width first (the height kept: weights 1 and 0, exact), then only those columns to the
    full height (the width kept), the same weights on the same values. OpenCV resizes
    arrays a few columns wide by another path (not the same rounding): at least 16
    columns are resized."""
    height, width = shape
    lo = max(0, min(x0, width - 16))
    hi = min(width, max(x1, lo + 16))
    if hi - lo < 16:
        return cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR)[:, x0:x1]
    wide = cv2.resize(small, (width, small.shape[0]), interpolation=cv2.INTER_LINEAR)
    cols = np.ascontiguousarray(wide[:, lo:hi])
    out = cv2.resize(cols, (hi - lo, height), interpolation=cv2.INTER_LINEAR)
    return out[:, x0 - lo : x1 - lo]


def _dark_small(small: np.ndarray, needle_contrast: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat illumination (grey closing) and needle pixels of a subsampled background.

    The closing fills dark structures narrower than the kernel: the needle, not the
    vignetting, which is smooth on that scale.
    """
    k = max(5, int(2 * round(min(small.shape) / 12) + 1))
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    flat_small = cv2.morphologyEx(small, cv2.MORPH_CLOSE, kernel)
    return flat_small, small < (1.0 - needle_contrast) * flat_small


def _small_mask(small: np.ndarray, dark_small: np.ndarray) -> np.ndarray:
    """The needle on the subsampled background (the largest dark connected region, not
    dark texture such as speckle), dilated by one sample."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(
        dark_small.astype(np.uint8), connectivity=8
    )
    if n <= 1:
        return np.zeros(small.shape, dtype=bool)
    bar = (labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
    if bar.mean() > 0.25:  # a bar does not cover a quarter of the frame: dark texture
        return np.zeros(small.shape, dtype=bool)
    return cv2.dilate(bar, np.ones((3, 3), np.uint8)).astype(bool)


class _NeedleMaskCache:
    """:func:`_small_mask` of a running mean's dark samples (:func:`_dark_small`); the
    last mask again while the dark samples are the same (it depends on them alone). The
    tracker's pre-roll and the polarity probe each keep one."""

    def __init__(self, needle_contrast: float) -> None:
        self.needle_contrast = needle_contrast
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def __call__(self, small: np.ndarray) -> np.ndarray:
        dark = _dark_small(small, self.needle_contrast)[1]
        if self._last is not None and np.array_equal(self._last[0], dark):
            return self._last[1]
        mask = _small_mask(small, dark)
        self._last = (dark, mask)
        return mask

    def clear(self) -> None:
        self._last = None


@dataclass(frozen=True)
class Blob:
    """Coarse detection: centre (px), radius from the bounding box (px), area (px^2).

    ``hull`` (centre x, y, radius px) is the bounding box of the dark regions that reach
    within the largest's radius of its box, where it differs from the largest's (a dark
    ring cut into arcs by a bright centre and the needle bar: the largest arc's centre
    lies on the ring, the hull's inside it), else None.
    """

    cx_px: float
    cy_px: float
    radius_px: float
    area_px2: float
    hull: tuple[float, float, float] | None = None


def detect_blob(
    frame: np.ndarray,
    background: BackgroundModel,
    *,
    onset_contrast: float = 0.02,
    onset_noise_k: float = 6.0,
    min_radius_px: float = 4.0,
) -> Blob | None:
    """Largest region darker than the background on a subsampled ratio image.

    The subsampling is :func:`onset_step` (plain decimation: a 3x3 mean on the decimated
    ratio image then lowers the noise).

    Parameters
    ----------
    frame : (H, W) uint8 or float
    background : BackgroundModel
    onset_contrast, onset_noise_k : float
        Darkening (fraction of the background, after the drift gain) that counts as
        bubble: at least ``onset_contrast`` and ``onset_noise_k`` times the robust noise
        of the smoothed ratio image of this frame.
    min_radius_px : float
        Smallest equivalent radius (full-resolution px) reported.

    Returns
    -------
    Blob or None
    """
    return _blob(frame, background.small, onset_contrast, min_radius_px,
                 onset_noise_k=onset_noise_k, exclude=background.small_mask)  # fmt: skip


@dataclass(frozen=True)
class _OnsetReference:
    """What :func:`_blob` needs of a subsampled background, computed once per background:
    the divisor ``max(small_bg, 1)`` and the samples whose ratio is replaced by the gain
    (unlit ones below ``min_light_fraction`` x its median, and ``exclude``)."""

    divisor: np.ndarray
    fill: np.ndarray


def _onset_reference(
    small_bg: np.ndarray, min_light_fraction: float = 0.25, exclude: np.ndarray | None = None
) -> _OnsetReference:
    fill = small_bg < min_light_fraction * _np_median(small_bg)
    if exclude is not None:
        fill |= exclude
    return _OnsetReference(np.maximum(small_bg, 1.0), fill)


def _blob(
    frame: np.ndarray,
    small_bg: np.ndarray | _OnsetReference,
    onset_contrast: float,
    min_radius_px: float = 4.0,
    min_light_fraction: float = 0.25,
    *,
    onset_noise_k: float = 6.0,
    exclude: np.ndarray | None = None,
) -> Blob | None:
    """:func:`detect_blob` on a subsampled background (or its :class:`_OnsetReference`,
    which then carries ``min_light_fraction`` and ``exclude``)."""
    ref = small_bg
    if not isinstance(ref, _OnsetReference):
        ref = _onset_reference(small_bg, min_light_fraction, exclude)
    step = onset_step(frame.shape)
    ratio = frame[::step, ::step].astype(np.float32)
    np.divide(ratio, ref.divisor, out=ratio)
    gain = _np_median(ratio[::4, ::4])
    if not gain > 0:
        return None
    # Unlit pixels (an opaque occluder, the needle's core) carry only noise in the ratio;
    # the needle: the ratio of two dark values flickers.
    ratio[ref.fill] = gain
    ratio = cv2.blur(ratio, (3, 3))
    if float(ratio.min()) >= (1.0 - onset_contrast) * gain:
        # Nothing darker than the least threshold (below: at least onset_contrast): the
        # mask below would be empty whatever this frame's noise (a still pre-onset frame).
        return None
    # The threshold comes from this frame's noise (robust spread of the smoothed ratio;
    # the bubble is a minority of the pixels), never below onset_contrast.
    flat = ratio[::2, ::2].reshape(-1)
    sigma = MAD_TO_SD * _median(np.abs(flat - _median(flat))) / gain
    threshold = max(onset_contrast, onset_noise_k * sigma)
    mask = (ratio < (1.0 - threshold) * gain).astype(np.uint8)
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
        hull=_blob_hull(stats[1:], i - 1, step) if n > 2 else None,
    )


def _blob_hull(stats: np.ndarray, i: int, step: int) -> tuple[float, float, float] | None:
    """(centre x, y, radius) px of the bounding box of the regions (``stats`` rows of
    :func:`cv2.connectedComponentsWithStats`, subsampled px) whose boxes come within the
    largest's (row ``i``) radius of its box, or None where that box is the largest's."""
    x0, y0 = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[:, cv2.CC_STAT_WIDTH], y0 + stats[:, cv2.CC_STAT_HEIGHT]
    reach = 0.25 * (stats[i, cv2.CC_STAT_WIDTH] + stats[i, cv2.CC_STAT_HEIGHT])
    near = (
        (x0 <= x1[i] + reach)
        & (x1 >= x0[i] - reach)
        & (y0 <= y1[i] + reach)
        & (y1 >= y0[i] - reach)
    )
    if np.count_nonzero(near) < 2:
        return None
    lx, ly, hx, hy = (
        int(x0[near].min()),
        int(y0[near].min()),
        int(x1[near].max()),
        int(y1[near].max()),
    )
    w, h = (hx - lx) * step, (hy - ly) * step
    return float(lx * step + (w - step) / 2), float(ly * step + (h - step) / 2), 0.25 * (w + h)


def _fraction(mask: np.ndarray) -> float:
    """``float(mask.mean())`` of a boolean array (the same division of the count by the
    size) without np.mean's per-call overhead."""
    return np.count_nonzero(mask) / mask.size if mask.size else math.nan


def _rms(values: np.ndarray) -> float:
    """``float(np.sqrt(np.mean(values**2)))`` of a float64 array, the same arithmetic
    (pairwise sum, division by the size) without np.mean's per-call overhead."""
    return math.sqrt(float(np.add.reduce(values * values)) / values.size)


def _clamp(values, lo, hi):
    """``np.clip`` without its per-call overhead (it dominates on arrays this small)."""
    return np.minimum(np.maximum(values, lo), hi)


def _median(values: np.ndarray) -> float:
    """Median (upper for even sizes) by partition: np.median's overhead dominates here."""
    k = len(values) // 2
    part = values.copy()  # np.partition without its dispatch: a copy partitioned in place
    part.partition(k)
    return float(part[k])


def _np_median(values: np.ndarray) -> float:
    """``np.median(values)`` of a float array, the same arithmetic (the mean of the two
    middle values in the array's dtype; NaN when any value is) without its per-call
    overhead, which dominates on the few hundred values of the onset detector."""
    flat = np.asarray(values).reshape(-1)
    n = flat.size
    k = n // 2
    if n >= 2048:
        # One selection: the k smallest lie left of part[k], the NaNs (sorted last) right
        # of it; a partition on three indices costs 5x as much on 14400 values.
        part = np.partition(flat, k)
        if np.isnan(part[k:].max()):
            return math.nan
        if n % 2:
            return float(part[k])
        return float(part[:k].max() + part[k]) / 2.0
    part = np.partition(flat, [k - 1, k, n - 1] if n % 2 == 0 else [k, n - 1])
    if np.isnan(part[-1]):
        return math.nan
    if n % 2:
        return float(part[k])
    return float(part[k - 1] + part[k]) / 2.0


def _bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples (float32) of ``image`` at float32 coordinates, clamped to the frame.

    ``cv2.remap`` on the image as it is: no float copy of a whole uint8 frame (which would
    cost more than the measurement). For uint8 it rounds each sample to a grey level; that
    adds 0.29 grey levels RMS, against ~3 of sensor noise and ~130 of edge contrast
    (0.006 px per edge point).
    """
    shape = np.shape(x)
    if len(shape) == 2:  # rays as a few long rows: OpenCV's cost is per row (same samples)
        wide = _long_rows(shape)
        x, y = np.reshape(x, wide), np.reshape(y, wide)
    out = cv2.remap(image, x, y, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(shape).astype(np.float32, copy=False)


@functools.lru_cache(maxsize=256)
def _long_rows(shape: tuple[int, int]) -> tuple[int, int]:
    """The shape of fewest rows (each under OpenCV's 32767 columns) that ``shape``'s rows
    join into: ``shape[0] / g`` rows of ``g`` rays, g the largest divisor that fits."""
    rows, cols = shape
    g = max((d for d in range(1, rows + 1) if rows % d == 0 and d * cols < 32767), default=1)
    return rows // g, g * cols


def _outer_crossing(
    profile: np.ndarray,
    level: float,
    confirm: bool = True,
    rim: float | None = None,
    contrast: float | None = None,
    light=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Outermost upward crossing of ``level`` along each row of ``profile``; with
    ``confirm``, only after at least two samples below it.

    Returns (sub-sample index, found) per row; the index is fractional: between the two
    samples that straddle the level, linearly interpolated, or, given the ``rim`` level
    and the ``contrast`` to the background, by :func:`_probit_fraction`; with ``light``
    (a map of ratios to light, :class:`_Light`) ``rim`` and ``contrast`` are in light and
    the probits are taken there (the blurred step is Gaussian in light).
    """
    below = profile < level
    up = below[:, :-1] > below[:, 1:]  # below, then not below (booleans: a & ~b)
    # Only a rim at least two samples wide counts: a single sample of noise below the
    # level beyond the edge (low rim contrast) is not an edge.
    if confirm:
        up[:, 1:] &= below[:, :-2]
        up[:, 0] = False
    n = up.shape[1]
    last = _last_true(up)
    up_start, start = _row_starts(len(profile), n)
    at = start + last  # flat index of [row, last] in profile (n + 1 columns)
    found = up.reshape(-1)[up_start + last]
    flat = profile.reshape(-1)
    p0, p1 = flat[at], flat[at + 1]
    frac = _clamp((level - p0) / np.where(p1 != p0, p1 - p0, 1.0), 0.0, 1.0)
    if contrast is not None and contrast > 0:
        if light is not None:
            p0, p1 = light.pair(p0, p1)
            level = light.of_levels(level)[0]
        frac = _probit_fraction(p0, p1, level, rim, contrast, frac)
    return last + frac, found


def _outer_crossings(
    profile: np.ndarray, levels: tuple[float, ...], rim: float, contrast: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[_outer_crossing(profile, lv, confirm=False, rim=rim, contrast=contrast) for lv in
    levels]`` in one pass over the rows stacked once per level: the same arithmetic (each
    level cast to the profile's dtype as a Python float is in the single call, its probit
    level to that of the probits), without a pass's ~25 numpy calls per level. Levels
    that are not Python floats (a numpy scalar is not cast down) take the single calls."""
    if not all(type(v) is float for v in (*levels, rim, contrast)):
        return [_outer_crossing(profile, lv, confirm=False, rim=rim, contrast=contrast)
                for lv in levels]  # fmt: skip
    m = len(profile)
    stacked = np.concatenate((profile,) * len(levels))
    lev = np.repeat(np.array(levels, dtype=np.float64).astype(profile.dtype), m)
    below = stacked < lev[:, None]
    up = below[:, :-1] > below[:, 1:]
    n = up.shape[1]
    last = _last_true(up)
    up_start, start = _row_starts(len(stacked), n)
    at = start + last
    found = up.reshape(-1)[up_start + last]
    flat = stacked.reshape(-1)
    p0, p1 = flat[at], flat[at + 1]
    frac = _clamp((lev - p0) / np.where(p1 != p0, p1 - p0, 1.0), 0.0, 1.0)
    if contrast is not None and contrast > 0:
        inv = 1.0 / contrast
        z = [float(ndtri(min(max((lv - rim) * inv, 0.02), 0.98))) for lv in levels]
        z_level = np.repeat(np.array(z, dtype=np.float64).astype(p0.dtype), m)
        frac = _probit_fraction(p0, p1, None, rim, contrast, frac, z_level=z_level)
    idx = last + frac
    return [(idx[i * m : (i + 1) * m], found[i * m : (i + 1) * m]) for i in range(len(levels))]


@functools.lru_cache(maxsize=64)
def _row_starts(m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the rows' first elements in an (m, n) and an (m, n + 1) array
    (``arange(m) * n``, ``arange(m) * (n + 1)``; read-only)."""
    rows = np.arange(m)
    out = (rows * n, rows * (n + 1))
    for a in out:
        a.flags.writeable = False
    return out


def _last_true(up: np.ndarray) -> np.ndarray:
    """Index of the last True of each row of a 2-D boolean array (n - 1 for a row without
    one): ``n - 1 - argmax(up[:, ::-1], axis=1)``. On the robust path's long rays from the
    Trues' flat indices (few: the crossings), as argmax on a reversed view is slow there."""
    m, n = up.shape
    if up.size < 16384:
        return n - 1 - np.argmax(up[:, ::-1], axis=1)
    last = np.full(m, n - 1, dtype=np.intp)
    at = np.flatnonzero(up)
    if at.size:
        row = at // n
        end = np.empty(at.size, dtype=bool)  # the last True of its row
        np.not_equal(row[1:], row[:-1], out=end[:-1])
        end[-1] = True
        last[row[end]] = at[end] - row[end] * n
    return last


def _probit_fraction(p0, p1, level, rim, contrast, linear, z_level=None):
    """Where between two samples ``p0 < level <= p1`` a blurred step crosses ``level``.

    A step from ``rim`` to ``rim + contrast`` blurred by a Gaussian is ``rim + contrast
    Phi((x - x0) / s)``: its probit ``Phi^-1((p - rim) / contrast)`` is linear in x, so
    interpolating the probits of the two samples finds the crossing of such an edge
    exactly, whatever its width. A straight line through the two samples instead misses
    it by up to 0.016 px at s = 1 sample (0.024 px at s = 0.8), by an amount that depends
    on where the samples fall on the edge: a bias that drifts with the bubble's size and
    growth, i.e. correlated from frame to frame (issue 9, benchmarks/bench_vision_ar_bias.py).
    Samples within 2 % of either level (a step sharper than the sampling, noise) keep the
    ``linear`` fraction. ``z_level``: the level's probit, given (per row: an array in the
    probits' dtype) instead of ``level``.
    """
    inv = 1.0 / contrast
    q0, q1 = (p0 - rim) * inv, (p1 - rim) * inv
    # A crossing has q0 < q_level <= q1; rows without one give NaN or out-of-range t here
    # and keep ``linear`` (their index is not used).
    z0 = ndtri(np.maximum(q0, 0.02))
    z1 = ndtri(np.minimum(q1, 0.98))
    if z_level is None:
        z_level = float(ndtri(min(max((level - rim) * inv, 0.02), 0.98)))
    t = (z_level - z0) / np.maximum(z1 - z0, 1e-6)
    return np.where((q0 > 0.02) & (q1 < 0.98) & (t >= 0.0) & (t <= 1.0), t, linear)


@dataclass(frozen=True)
class PolarOutline:
    """A closed outline as r(theta) about (cx_px, cy_px), px: on a uniform grid of angles,
    or at the angles ``theta_rad`` (increasing, in [0, 2 pi)) of an outline through its
    points (one with a feature the series cannot carry: a tip, a cusp; ``feature`` True).

    ``a_px`` is its largest radius (the size that sets a tracking band).
    """

    cx_px: float
    cy_px: float
    r_px: np.ndarray
    a_px: float
    theta_rad: np.ndarray | None = None
    feature: bool = False

    def angles(self) -> np.ndarray:
        """The angles of ``r_px`` (rad)."""
        if self.theta_rad is not None:
            return self.theta_rad
        return _angle_grid(len(self.r_px))[0]

    def polar_radius(self, theta: np.ndarray) -> np.ndarray:
        """Distance from the centre to the outline along the directions ``theta`` (rad)."""
        t = np.asarray(theta) % (2 * math.pi)
        if self.theta_rad is None:
            return _interp_on_grid(t, self.r_px)
        return np.interp(t, self.angles(), self.r_px, period=2 * math.pi)

    def mean_square_radius(self) -> float:
        """Mean of r^2 over the angle (px^2): ``A / pi``."""
        if self.theta_rad is None:
            return float(np.mean(self.r_px**2))
        x, y = self.r_px * np.cos(self.theta_rad), self.r_px * np.sin(self.theta_rad)
        return _polygon_area(x, y) / math.pi


@dataclass(frozen=True)
class FrameMeasure:
    """Outline measures of one frame, px.

    Attributes
    ----------
    ok : bool
        True when the outline is reliable (quality ``ok`` or ``clipped``).
    reason : str
        Why not ok (empty when ok).
    quality : str
        ``ok``, ``clipped``, ``unsure`` or ``no_bubble`` (see module docstring).
    clipped : bool
        Some rays left the frame before reaching background.
    area_px2, perimeter_px, r_eff_px : float
        Outline area, perimeter and ``2A/P`` (eq. 11); NaN unless ok.
    ellipse : EllipseFit or None
        Direct least-squares ellipse of the edge points.
    points_xy : (N, 2) float array
        Sub-pixel outline points found off the needle and inside the frame, px.
    used : (N,) bool
        Which of ``points_xy`` entered the final ellipse fit.
    n_rays : int
    valid_fraction : float
        Fraction of rays with an edge point usable for the fit.
    needle_fraction : float
        Fraction of rays whose edge point lies on the needle.
    level : float
        Half level used (ratio units, gain-corrected).
    rim_contrast : float
        ``background - rim`` (ratio units); 0 means no lens.
    path : str
        ``cheap`` or ``robust``.
    edge_width_px : float
        Median 25-75 % width of the edge along the rays, px.
    measures : str
        Which measures stand (:data:`MEASURES`).
    ellipse_ok : bool
        The ellipse describes the outline (its axes, AR and angle stand).
    visible_fraction : float
        Fraction of the outline inside the frame (1 unless clipped; for a clipped frame,
        of the perimeter of its arc model).
    edge_noise_px : float
        Edge-position noise of this frame (step 6), px.
    jitter_px : float
        Robust RMS of the points about the smoothed outline, px.
    r_eff_sd_px : float
        Standard deviation of ``r_eff_px`` (statistical; from the arc model when clipped).
    outline : PolarOutline or None
        The smoothed outline (unclipped frames): the tracking band of the next frame.
    shape_fit : EllipseFit or None
        The shape the centroid and a clipped frame's A and P come from (the ellipse, or
        a circle as an ``EllipseFit`` with ``a = b``).
    outline_lost : bool
        The frame has no usable outline (none found, too few rays, or too jagged).
    bridged_share : float
        Share of the ellipse's perimeter (arc length) the ellipse bridges without edge
        points (:func:`bridged_share`) when that makes the frame unsure, else 0.
    rim_noise : float
        Per-sample noise of the ray samples beside the edge where the rim and background
        levels were read (ratio units; NaN without a rim): ``rim_contrast`` over it is how
        far the rim stands out of this frame's noise.
    blurred : FrameMeasure or None
        Of a frame unsure only by its edge width (the plain width limit or the motion-blur
        check): the measure it would be without that limit. A bubble's first frames may
        take it back (step 12b, ``_MovieTracker._take_back``).
    small : FrameMeasure or None
        Of a frame unsure only by ``min_semi_minor_px`` whose static blur's bias on the
        outline, ``(s / b)^2`` (s the blur sd measured in the frame), is within
        ``max_clipped_r_eff_sd_fraction``: the measure it would be without that floor.
        A bubble's first frames may take it back as step 12b's do (step 12c,
        ``_MovieTracker._take_back``).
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
    measures: str = "none"
    ellipse_ok: bool = False
    visible_fraction: float = math.nan
    edge_noise_px: float = math.nan
    jitter_px: float = math.nan
    r_eff_sd_px: float = math.nan
    outline: PolarOutline | None = None
    shape_fit: EllipseFit | None = None
    outline_lost: bool = True
    bridged_share: float = 0.0
    rim_noise: float = math.nan
    blurred: FrameMeasure | None = None
    small: FrameMeasure | None = None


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


@dataclass(frozen=True)
class RaySamples:
    """Gain-corrected ratio samples along rays (step 2).

    ``ratio[i, j]`` is frame / background / gain at ``r_lo[i] + j step`` along ray i from
    (cx, cy); samples outside the frame (``inside`` False) are set to 1 (background).
    """

    cx: float
    cy: float
    theta: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    r_lo: np.ndarray
    step: float
    ratio: np.ndarray
    inside: np.ndarray
    gain: float = 1.0

    @property
    def n_rays(self) -> int:
        return len(self.theta)

    @property
    def n_samples(self) -> int:
        return self.ratio.shape[1]


def _ratio_p90(frame: np.ndarray, background: BackgroundModel) -> float:
    """90th percentile of frame / background on the decimated grid of the onset detector:
    the background's level in a frame (background covers at least a tenth of any frame)."""
    step = onset_step(frame.shape)
    flat = frame[::step, ::step].astype(np.float32)
    np.divide(flat, background.small_divisor, out=flat)
    flat = flat.reshape(-1)  # a new array (astype): partitioned in place
    k = int(0.9 * (len(flat) - 1))
    flat.partition(k)
    return float(flat[k])


def sample_rays(
    frame: np.ndarray,
    background: BackgroundModel,
    *,
    centre_xy_px: tuple[float, float],
    radius_px: float,
    prior: EllipseFit | PolarOutline | None,
    band_px: float | None,
    band_shift_px: float,
    options: SegmentOptions,
) -> RaySamples | None:
    """Step 2: ratio samples along rays; None when too few samples stay in the frame."""
    cx, cy = (float(v) for v in centre_xy_px)
    n_rays = int(
        _clamp(round(2 * math.pi * radius_px / options.ray_spacing_px), options.min_rays,
               options.max_rays)
    )  # fmt: skip
    feature = (
        band_px is not None
        and isinstance(prior, PolarOutline)
        and prior.feature
        and (cx, cy) == (prior.cx_px, prior.cy_px)
    )
    if feature:
        theta = arc_length_angles(prior, n_rays)
        ux, uy = np.cos(theta), np.sin(theta)
    else:
        theta, ux, uy = _angle_grid(n_rays)  # cached per ray count (read-only)
    if band_px is None:
        r_lo = np.zeros(n_rays)
        r_hi = np.full(n_rays, 2.0 * radius_px + 10.0)
    else:
        if prior is None:
            r_mid = np.full(n_rays, radius_px)
        elif (cx, cy) == (prior.cx_px, prior.cy_px):
            r_mid = prior.polar_radius(theta)
        elif isinstance(prior, EllipseFit):
            r_mid = prior.radius_along(cx, cy, theta)
        else:
            r_mid = np.full(n_rays, radius_px)
        if feature:
            # A feature outline (a tip far beyond its mean radius) grows about its centre
            # in proportion: the band follows r (1 + shift / R), R its mean radius.
            r_mid = r_mid * (1.0 + band_shift_px / max(_equivalent_radius(prior), 1.0))
        else:
            r_mid = r_mid + band_shift_px
        r_lo = np.maximum(r_mid - band_px, 0.0)
        r_hi = r_mid + band_px
    step = float(options.sample_step_px)
    n_samples = int(math.ceil((r_hi - r_lo).max() / step)) + 1
    ratio, inside = _ray_ratio(frame, background, cx, cy, ux, uy, r_lo, n_samples, step)
    # Gain (drift, flash) from the outer end of the rays that stay in the frame, unless
    # those lie inside a bubble larger than the frame: never below the 90th percentile of
    # the decimated frame ratio (background covers at least a tenth of any frame; the
    # small upward bias does not matter, the levels are re-measured at the edge).
    tail = max(3, n_samples // 8)
    every = bool(inside.all())  # then no mask to apply
    outer = ratio[:, -tail:].reshape(-1) if every else ratio[:, -tail:][inside[:, -tail:]]
    if outer.size < 8 and inside.sum() < 8 * tail:
        return None
    # Rays longer than a strip frame (a bubble larger than its height) have no outer end
    # inside it: then the frame's 90th percentile alone.
    gain = _ratio_p90(frame, background)
    # The outer median (_median: the upper one) can only win when at most half the outer
    # samples are <= the 90th percentile; else max() keeps that (usual on this clip).
    if outer.size >= 8 and np.count_nonzero(outer <= np.float64(gain)) <= len(outer) // 2:
        gain = max(_median(outer), gain)
    ratio /= gain
    # Outside the frame the profile is background, so that a ray leaving the frame
    # produces no crossing there; such rays are marked clipped (classify_rays).
    if not every:
        ratio[~inside] = 1.0
    return RaySamples(cx, cy, theta, ux, uy, r_lo, step, ratio, inside, gain)


def arc_length_angles(outline: PolarOutline, n: int) -> np.ndarray:
    """``n`` directions (rad, increasing in [0, 2 pi)) from the outline's centre that meet
    it at equal steps of its arc length.

    Rays at equal angles meet an outline with a tip far beyond its mean radius (a penny
    crack seen edge-on, AR 8: 7 % of the perimeter between rays 128 equal angles apart)
    at long intervals next to the tip, where it runs almost along them; at equal arc
    length every stretch of the outline gets its share. The sequence starts at the
    outline's farthest point (a tip), so that one ray meets it.
    """
    t = outline.angles()
    r = outline.r_px
    x, y = r * np.cos(t), r * np.sin(t)
    seg = np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y)
    start = int(np.argmax(r))
    t, seg = np.roll(t, -start), np.roll(seg, -start)
    t_unwrapped = t[0] + np.r_[0.0, np.cumsum((np.diff(t)) % (2 * math.pi))]
    s = np.r_[0.0, np.cumsum(seg)]
    nodes = np.r_[t_unwrapped, t_unwrapped[0] + 2 * math.pi]
    theta = np.interp(np.arange(n) * (s[-1] / n), s, nodes) % (2 * math.pi)
    return np.sort(theta)


def _ray_ratio(frame, background, cx, cy, ux, uy, r_lo, n_samples, step):
    """frame / background sampled along rays from (cx, cy) (not yet gain-corrected), and
    which samples lie inside the frame."""
    if len(ux) * n_samples >= 16384:  # the robust path's long rays: often the same again
        xs, ys, inside, bg = _robust_ray_geometry(frame.shape, background, cx, cy, ux, uy,
                                                  r_lo, n_samples, step)  # fmt: skip
        ratio = _bilinear(frame, xs, ys)
        return np.divide(ratio, bg, out=ratio), inside
    height, width = frame.shape
    s = (r_lo[:, None] + step * np.arange(n_samples)[None, :]).astype(np.float32)
    xs = np.float32(cx) + ux[:, None].astype(np.float32) * s
    ys = np.float32(cy) + uy[:, None].astype(np.float32) * s
    inside = _in_frame(xs, ys, width, height)
    bg = _bilinear(background.image, xs, ys)  # new arrays: the division in place
    ratio = _bilinear(frame, xs, ys)
    return np.divide(ratio, np.maximum(bg, 1.0, out=bg), out=ratio), inside


def _robust_ray_geometry(shape, background, cx, cy, ux, uy, r_lo, n_samples, step):
    """The sample positions of :func:`_ray_ratio`, which of them lie in the frame and
    ``max(background there, 1)``, all read-only; the last ones again when the rays are
    the same (the robust calls from a tracked centre that stays put while the frames
    fail: a collapse, a lost run; a frame's second call starts from the blob), kept on
    the background model (the last two sets)."""
    key = (shape, float(cx), float(cy), int(n_samples), float(step), ux.tobytes(),
           uy.tobytes(), np.asarray(r_lo, dtype=np.float64).tobytes())  # fmt: skip
    cache = background.__dict__.setdefault("_ray_geometry", {})  # frozen: not via setattr
    if key in cache:
        cache[key] = cache.pop(key)  # the most recent last
        return cache[key]
    height, width = shape
    s = (r_lo[:, None] + step * np.arange(n_samples)[None, :]).astype(np.float32)
    xs = np.float32(cx) + ux[:, None].astype(np.float32) * s
    ys = np.float32(cy) + uy[:, None].astype(np.float32) * s
    inside = _in_frame(xs, ys, width, height)
    bg = _bilinear(background.image, xs, ys)
    np.maximum(bg, 1.0, out=bg)
    for a in (xs, ys, inside, bg):
        a.flags.writeable = False
    cache[key] = (xs, ys, inside, bg)
    if len(cache) > 2:
        del cache[next(iter(cache))]  # the least recent
    return xs, ys, inside, bg


def _in_frame(xs: np.ndarray, ys: np.ndarray, width: int, height: int) -> np.ndarray:
    """``(xs >= 0) & (xs <= width - 1) & (ys >= 0) & (ys <= height - 1)``; on the many
    samples of rays from the centre (robust path) first by their extremes, which decide
    it at once when every sample lies in the frame."""
    if xs.size >= 16384 and (
        xs.min() >= 0 and xs.max() <= width - 1 and ys.min() >= 0 and ys.max() <= height - 1
    ):
        return np.ones(xs.shape, dtype=bool)
    return (xs >= 0) & (xs <= width - 1) & (ys >= 0) & (ys <= height - 1)


def _rim_depth_px(r_px: np.ndarray) -> np.ndarray:
    """How far inside the edge :func:`find_edge` samples the rim: clip(0.15 r, 2, 4) px."""
    return _clamp(0.15 * r_px, 2.0, 4.0)


@dataclass(frozen=True)
class EdgeCrossings:
    """Step 4: per-ray crossing index (fractional sample), found flag, levels."""

    idx: np.ndarray
    found: np.ndarray
    level: float
    bg_level: float
    rim_contrast: float
    normal_cos: np.ndarray | None = None  # cos(ray, outline normal) per ray (ray_normal_cosine)
    rim_depth_px: np.ndarray | None = None  # per ray, how far inside the edge the rim was read
    rim_level: float | None = None  # the rim read (ratio); None: 2 level - bg_level
    light: _Light | None = None  # ratio -> light of this frame (a non-linear transfer)
    rim_resolved: float = 0.0  # blur sd (px, light) where the rim was read past it
    # (_fading_rim): no step 6b, the outline moved out by the blur's curvature bias
    rim_noise: float = math.nan  # per-sample noise of the levels' last pass (ratio units)

    @property
    def rim(self) -> float:
        """The rim level read (ratio units)."""
        return 2.0 * self.level - self.bg_level if self.rim_level is None else self.rim_level


# Rays farther than this from the outline's normal (cos below 0.5, 60 deg) meet the edge so
# obliquely that the samples a fixed distance along them inside and outside the edge
# (rim, background) lie within half that distance of it, in the blur: they measure no
# levels and no edge width while enough others do.
_OBLIQUE_COS = 0.5


def ray_normal_cosine(theta: np.ndarray, r_px: np.ndarray, found: np.ndarray) -> np.ndarray:
    """Cosine of the angle between each ray and the outline's normal where it crosses it.

    From the crossings themselves (``r_px`` along rays at angles ``theta``, increasing):
    ``tan = (dr / dtheta) / r``, central differences over the neighbouring rays with a
    crossing. 1 where unknown. An ordinary bubble (an ellipse up to AR 3.4) has every
    ray within 60 deg of the normal; next to the sharp tip of a penny crack seen edge-on
    the rays run almost along the outline.
    """
    every = bool(found.all())
    index = None if every else np.flatnonzero(found)
    t, r = (theta, r_px) if every else (theta[index], r_px[index])
    if len(t) < 3:
        return np.ones(len(theta))
    # Central differences with the cyclic neighbours (slices: np.roll costs more here).
    dt = np.concatenate(
        ([t[1] - t[-1] + 2 * math.pi], t[2:] - t[:-2], [t[0] - t[-2] + 2 * math.pi])
    )
    dr = np.concatenate(([r[1] - r[-1]], r[2:] - r[:-2], [r[0] - r[-2]]))
    tan = dr / (np.maximum(dt, 1e-9) * np.maximum(r, 1e-9))
    cos_found = 1.0 / np.sqrt(1.0 + tan * tan)
    if every:
        return cos_found
    cos = np.ones(len(theta))
    cos[index] = cos_found
    return cos


class _Light:
    """Ratio samples (frame / background / gain) to light ratios under a transfer curve:
    ``light(r B) / light(B)``, ``B`` the background's grey level at the edge (x gain),
    so that the background is 1 in both; :meth:`ratio` is the inverse."""

    def __init__(self, transfer: Transfer, grey_bg: float) -> None:
        self.transfer, self.grey = transfer, float(grey_bg)
        self.table = grey_table(transfer)  # np.interp, not the curve's powers (speed)
        self.l_bg = max(transfer.light1(self.grey), 1e-6)

    def __call__(self, ratio):
        return np.interp(np.asarray(ratio) * self.grey, *self.table) / self.l_bg

    def ratio(self, light):
        grey, lut = self.table
        return np.interp(np.asarray(light) * self.l_bg, lut, grey) / self.grey

    def pair(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two arrays of ratios in light, by one interpolation."""
        both = self(np.concatenate([a, b]))
        return both[: len(a)], both[len(a) :]

    def of_levels(self, *ratios: float) -> tuple[float, ...]:
        """Scalar ratios in light (the curve itself, no array overhead)."""
        t = self.transfer
        return tuple(t.light1(r * self.grey) / self.l_bg for r in ratios)

    def ratio_of(self, light: float) -> float:
        """The ratio of a scalar light level."""
        return self.transfer.code1(light * self.l_bg) / self.grey


def _transfer_of(options: SegmentOptions) -> Transfer:
    """The transfer curve the options name; ``auto`` unresolved (frames given without a
    file: :func:`segment_movie` called directly) is linear, the grey levels as they are
    (:func:`segment_sample` resolves ``auto`` from the file: its tag, else
    :data:`cavrheo.transfer.UNTAGGED`); for ``bright_bubble`` (frames inverted) the curve
    of the inverted grey levels."""
    spec = options.transfer
    curve = parse_transfer("linear" if spec == "auto" else spec)
    return replace(curve, inverted=True) if options.bright_bubble is True else curve


def _edge_light(rays, background, xi, yi, sel, transfer) -> _Light | None:
    """:class:`_Light` of a frame from the background's grey level at the crossings
    ``(xi, yi)`` of the ``sel`` rays (their median, x gain); None for a linear curve
    (every level of the edge is then invariant to the affine code range)."""
    if transfer is None or transfer.is_linear or background is None:
        return None
    grey = _median(background.image[yi[sel], xi[sel]]) * rays.gain
    return _Light(transfer, max(grey, transfer.black + 1.0))


def _fading_rim(frame, background, rays, idx, sel, rim_l, bg_l, light, cos):
    """The rim and background levels (light) that put the half level on the edge of a
    rim whose transmission rises inward (a thick lens fading toward its centre), or
    ``(rim_l, bg_l)``.

    Blurred by a Gaussian of sd s, a step from a rim ``T(x) = t0 + m |x|`` (x inside) to
    the background crosses ``(bg + T(0.8 s)) / 2`` at the edge, to first order in m
    (``int_0^inf u phi(u / s) du / s = 0.399 s``): the level is taken from the rim
    extrapolated linearly to 0.8 s from its medians 2.5 s + 1 px and max(1.5 s, 2 px)
    deeper (past the blur; fresh samples along the rays near the normal, on the normal),
    s from the light's slope at the crossings; the background 2.5 s + 1 px outside. Both are
    read past the blur, so the level no longer depends on where the pass put the crossing
    (at 1080p the PSF reaches past step 4's 4 px caps). Where the rim is read well inside
    the bubble (both depths within 0.2 of the radius, its 10th percentile over the rays:
    an elongated lens' flanks) and is no thin dark line (the first
    sample within a quarter of the contrast of the rim read, the second within a quarter
    of the first: else the interior's rise is in reach, step 6b's case); extrapolated
    only where it rises inward. Returns the levels and the blur sd (0: not read)."""
    ratio, step = rays.ratio, rays.step
    c_l = bg_l - rim_l
    if not c_l > 0 or sel.sum() < 16:
        return rim_l, bg_l, 0.0
    rows = np.nonzero(sel)[0]
    # s from the light's slope between the two samples that straddle each crossing, on
    # the normal: a blurred step rises by c (Phi(h / 2s) - Phi(-h / 2s)) over h = step.
    i0 = _clamp(np.floor(idx[rows]).astype(int), 0, rays.n_samples - 2)
    p0, p1 = ratio[rows, i0], ratio[rows, i0 + 1]
    if light is not None:
        p0, p1 = light.pair(p0, p1)
    rise = _median((p1 - p0) / np.maximum(cos[rows], _OBLIQUE_COS)) / c_l
    if not (math.isfinite(rise) and rise > 0):
        return rim_l, bg_l, 0.0
    s = step / (2.0 * float(ndtri(0.5 + 0.5 * min(rise, 0.98))))
    d1 = 2.5 * s + 1.0
    d2 = d1 + max(1.5 * s, 2.0)
    r_cross = rays.r_lo[rows] + idx[rows] * step
    # Within 0.2 of the smallest radii (10th percentile: the flanks of an elongated lens).
    if not d2 <= 0.2 * float(np.partition(r_cross, len(r_cross) // 10)[len(r_cross) // 10]):
        return rim_l, bg_l, 0.0
    c = np.maximum(cos[rows], _OBLIQUE_COS)
    dist = np.maximum(r_cross[None, :] + np.array([[-d1], [-d2], [d1]]) / c[None, :], 0.0)
    xs = (rays.cx + rays.ux[rows][None, :] * dist).astype(np.float32)
    ys = (rays.cy + rays.uy[rows][None, :] * dist).astype(np.float32)
    height, width = frame.shape
    inside = ((xs >= 0) & (xs <= width - 1) & (ys >= 0) & (ys <= height - 1)).all(axis=0)
    if inside.sum() < 16:
        return rim_l, bg_l, 0.0
    vals = _bilinear(frame, xs, ys) / np.maximum(_bilinear(background.image, xs, ys), 1.0)
    m1, m2, b1 = (_median(v[inside]) / rays.gain for v in vals)
    if light is not None:
        m1, m2, b1 = light.of_levels(m1, m2, b1)
    if not (m1 - rim_l < 0.25 * c_l and m2 - m1 < 0.25 * c_l):  # a thin rim: step 6b
        return rim_l, bg_l, 0.0
    return max(m1 - max(m2 - m1, 0.0) * (d1 - 0.8 * s) / (d2 - d1), 0.0), b1, s


def find_edge(
    rays: RaySamples,
    needle_mask: np.ndarray,
    *,
    level: float | None,
    n_level_passes: int,
    min_rim_contrast: float,
    rim_noise_k: float = 4.0,
    transfer: Transfer | None = None,
    frame: np.ndarray | None = None,
    background: BackgroundModel | None = None,
    fading_rim: bool = False,
) -> tuple[EdgeCrossings | None, str]:
    """Step 4: outermost crossings of the half level between rim and background.

    There is a rim when ``background - rim`` is at least ``min_rim_contrast`` and
    ``rim_noise_k`` times the robust spread of the background samples (this frame's
    noise, ratio units). Returns the crossings, or None and the reason (no rim contrast,
    no edge). With a non-linear ``transfer`` (and the ``background``) the half level is
    the light's, ``g((g^-1(rim) + g^-1(bg)) / 2)``, and the crossings are interpolated
    in light; with ``fading_rim`` (and ``frame``) the last pass's rim level is that of
    :func:`_fading_rim`.
    """
    ratio, step = rays.ratio, rays.step
    height, width = needle_mask.shape
    if level is None:
        # First pass halfway between background and the darkest 5 % of the samples (the
        # rim), so that a faint lens is not missed by a fixed level.
        flat = ratio.reshape(-1)
        k = len(flat) // 20
        lev = 0.5 * (1.0 + float(np.partition(flat, k)[k]))
    else:
        lev = float(level)
    rows = np.arange(rays.n_rays)
    bg_level, rim_depth, rim_read, light, resolved = 1.0, None, None, None, 0.0
    noise = math.nan
    idx, found = _outer_crossing(ratio, lev)
    for k in range(n_level_passes):
        # Levels are measured off the needle: there the ratio of two bilinear samples
        # across the bar's sharp edges is not the ratio of the underlying images.
        r_first = rays.r_lo + idx * step
        xi = _clamp(np.rint(rays.cx + rays.ux * r_first).astype(int), 0, width - 1)
        yi = _clamp(np.rint(rays.cy + rays.uy * r_first).astype(int), 0, height - 1)
        clear = found & ~needle_mask[yi, xi]
        if clear.sum() < 6:
            break
        # Levels from the rays that meet the edge near its normal (_OBLIQUE_COS), when
        # enough do.
        cos_pass = ray_normal_cosine(rays.theta, r_first, found)
        normal = clear & (cos_pass >= _OBLIQUE_COS)
        if normal.sum() >= 16:
            clear = normal
        # Rim: the darkest of the rays' median levels 1 px ... clip(0.15 r, 2, 4) px inside
        # (the PSF tail makes the first samples brighter; a lens whose dark rim is thin or
        # fades inward is darkest near the edge, and a level sampled deeper would put the
        # half level outside the outline: _rim_levels); background 4 px outside; the half
        # level between.
        (i_in, rim), (i_out, bg) = _rim_levels_sides(
            ratio, idx, rows, clear, (-_rim_depth_px(r_first), np.full(len(idx), 4.0)), step
        )
        rim_depth = (idx - i_in) * step
        # Per-sample noise from both sides of the edge (each ray must see the edge), over
        # at least 16 rays (all rays with a crossing if too few are off the needle).
        sel = clear if clear.sum() >= 16 else found
        spread = np.abs(np.concatenate([ratio[rows[sel], i_out[sel]] - bg,
                                        ratio[rows[sel], i_in[sel]] - rim]))  # fmt: skip
        noise = MAD_TO_SD * _median(spread) if sel.sum() >= 16 else math.inf
        limit = max(min_rim_contrast, rim_noise_k * noise)
        if not (bg - rim) >= limit:
            return None, f"no rim (contrast {bg - rim:.3f} < {limit:.3f})"
        light = _edge_light(rays, background, xi, yi, clear, transfer)
        if light is None and not fading_rim:
            lev, bg_level = 0.5 * (rim + bg), bg
            idx, found = _outer_crossing(ratio, lev, rim=rim, contrast=bg - rim)
            continue
        rim_read, bg_level = rim, bg
        rim_l, bg_l = (rim, bg) if light is None else light.of_levels(rim, bg)
        if fading_rim and frame is not None and k == n_level_passes - 1:
            rim_l, bg_l, resolved = _fading_rim(frame, background, rays, idx, clear, rim_l,
                                                bg_l, light, cos_pass)  # fmt: skip
        half_l = 0.5 * (rim_l + bg_l)
        lev = half_l if light is None else light.ratio_of(half_l)
        idx, found = _outer_crossing(ratio, lev, rim=rim_l, contrast=bg_l - rim_l, light=light)
    if found.sum() < 6:
        return None, "no edge found"
    cos = ray_normal_cosine(rays.theta, rays.r_lo + idx * step, found)
    if rim_read is None:
        return EdgeCrossings(idx, found, lev, bg_level, 2.0 * (bg_level - lev), cos,
                             rim_depth, rim_noise=noise), ""  # fmt: skip
    return EdgeCrossings(idx, found, lev, bg_level, bg_level - rim_read, cos, rim_depth,
                         rim_read, light, resolved, noise), ""  # fmt: skip


def _rim_levels(ratio, idx, rows, clear, d_max_px, step):
    """Level samples of :func:`find_edge` on one side of the edge: inside (``d_max_px``
    negative: the rim, darkest) or outside (positive: the background, brightest). Per ray
    the sample index ``d`` px from the edge and the level, for the distance ``d`` (1 px,
    2 px, ... up to each ray's ``|d_max_px|``) whose median over the ``clear`` rays is the
    extreme one. A flat rim and background give the farthest levels, as single distances
    did (the PSF tail makes the nearer samples less extreme); a thin dark rim or one fading
    inward gives the level at its darkest, and sharpening's undershoot inside the edge is
    met by its overshoot outside, so the half level stays on the edge."""
    return _rim_levels_sides(ratio, idx, rows, clear, (d_max_px,), step)[0]


def _rim_levels_sides(ratio, idx, rows, clear, d_maxes, step):
    """:func:`_rim_levels` for each of ``d_maxes`` (both sides of the edge), the samples of
    all of them gathered and their medians taken in one call each (rows of one
    partition are independent: the same order statistics)."""
    n = ratio.shape[1]
    signs, i_sides = [], []
    for d_max_px in d_maxes:
        sign = 1.0 if float(np.max(d_max_px)) > 0 else -1.0
        reach = np.abs(d_max_px)
        # All distances at once (one row each), the same arithmetic as one at a time: the
        # median of each row is its middle order statistic (_median), the first largest wins.
        d = np.minimum(
            np.arange(1, int(math.ceil(float(np.max(reach)) / step)) + 1)[:, None] * step, reach
        )
        signs.append(sign)
        i_sides.append(_clamp(np.rint(idx + sign * d / step).astype(int), 0, n - 1))
    i_all = i_sides[0] if len(i_sides) == 1 else np.concatenate(i_sides)
    values = ratio[rows[clear], i_all[:, clear]]
    m = values.shape[1] // 2
    medians = np.partition(values, m, axis=1)[:, m].astype(np.float64)
    out, start = [], 0
    for sign, i_side in zip(signs, i_sides, strict=True):
        levels = sign * medians[start : start + len(i_side)]
        start += len(i_side)
        levels[np.isnan(levels)] = -math.inf  # a NaN level never won
        k = int(np.argmax(levels))
        if not levels[k] > -math.inf:
            out.append((None, sign * -math.inf))
        else:
            out.append((i_side[k], sign * float(levels[k])))
    return out


@dataclass(frozen=True)
class RayClasses:
    """Step 5: edge points (x, y) and why each ray is or is not fitted."""

    ex: np.ndarray
    ey: np.ndarray
    clipped: np.ndarray
    on_needle: np.ndarray
    usable: np.ndarray


def classify_rays(rays: RaySamples, edge: EdgeCrossings, needle_mask: np.ndarray) -> RayClasses:
    """Step 5: clipped, needle and band-edge rays; the rest are usable."""
    height, width = needle_mask.shape
    idx, found, step, n = edge.idx, edge.found, rays.step, rays.n_samples
    rows = np.arange(rays.n_rays)
    r_edge = rays.r_lo + idx * step
    ex, ey = rays.cx + rays.ux * r_edge, rays.cy + rays.uy * r_edge
    # A ray is clipped when the bubble reaches the frame border along it: no crossing and
    # the last sample in the frame still below the level, or the edge at the border, or
    # background not confirmed inside the frame beyond the edge.
    near_border = (
        (ex < _BORDER_PX)
        | (ex > width - 1 - _BORDER_PX)
        | (ey < _BORDER_PX)
        | (ey > height - 1 - _BORDER_PX)
    )
    if rays.inside.all():  # no ray leaves the frame: only the edge at the border clips
        clipped = found & near_border
    else:
        i_last = _clamp(rays.inside.sum(axis=1) - 1, 0, n - 1)
        runs_out = ~rays.inside[:, -1] & (rays.ratio[rows, i_last] < edge.level)
        conf_inside = rays.inside[rows, _clamp(np.ceil(idx + 3.0 / step).astype(int), 0, n - 1)]
        # A ray whose search band leaves the frame without a crossing cannot see the edge
        # either (a bubble far larger than the frame): clipped too.
        runs_out |= ~rays.inside[:, -1] & ~found
        clipped = (runs_out & ~found) | (found & (near_border | ~conf_inside))
    exi = _clamp(np.rint(ex).astype(int), 0, width - 1)
    eyi = _clamp(np.rint(ey).astype(int), 0, height - 1)
    on_needle = found & needle_mask[eyi, exi]
    # A crossing at either end of the band means the outline may lie outside the band.
    margin = 2.0 / step
    at_band_edge = found & (((idx < margin) & (rays.r_lo > 0)) | (idx > n - 1 - margin))
    usable = found & ~clipped & ~on_needle & ~at_band_edge
    return RayClasses(ex, ey, clipped, on_needle, usable)


def needle_hidden(
    rays: RaySamples,
    edge: EdgeCrossings,
    rc: RayClasses,
    fit: EllipseFit,
    used: np.ndarray,
    needle_mask: np.ndarray,
) -> RayClasses:
    """Step 5c: a usable ray off the robust ellipse (not an inlier) whose samples beyond
    its crossing enter the needle inside that ellipse is a needle ray.

    The needle is in front of the bubble: a ray that runs into it before the ellipse of
    the other rays cannot see the outline, and its outermost crossing is a line inside the
    bubble (a crack, the edge of a speck: a run of such rays beside the needle was taken
    for an inward feature of the outline, R_eff -20 %, carried on by the prior). A ray
    whose crossing lies on the ellipse (an inlier), or whose needle lies beyond it (a
    bubble beside the tip), keeps its crossing. Returns ``rc`` with those rays moved from
    usable to on_needle (the same object when there is none).
    """
    cand = np.nonzero(rc.usable & ~used)[0]
    if not cand.size or not needle_mask.any():
        return rc
    height, width = needle_mask.shape
    j = np.arange(rays.n_samples)
    beyond = j[None, :] > edge.idx[cand, None]
    r = rays.r_lo[cand, None] + j[None, :] * rays.step
    x = rays.cx + rays.ux[cand, None] * r
    y = rays.cy + rays.uy[cand, None] * r
    c, s = math.cos(math.radians(fit.angle_deg)), math.sin(math.radians(fit.angle_deg))
    dx, dy = x - fit.cx_px, y - fit.cy_px
    inside = ((dx * c + dy * s) / fit.a_px) ** 2 + ((dy * c - dx * s) / fit.b_px) ** 2 < 1.0
    xi = _clamp(np.rint(x).astype(int), 0, width - 1)
    yi = _clamp(np.rint(y).astype(int), 0, height - 1)
    hidden = (beyond & inside & rays.inside[cand] & needle_mask[yi, xi]).any(axis=1)
    if not hidden.any():
        return rc
    usable, on_needle = rc.usable.copy(), rc.on_needle.copy()
    usable[cand[hidden]] = False
    on_needle[cand[hidden]] = True
    return replace(rc, usable=usable, on_needle=on_needle)


def beyond_band(rays: RaySamples, edge: EdgeCrossings, needle_mask: np.ndarray) -> np.ndarray:
    """Rays whose search band ends inside the lens: no crossing, the last sample in the
    frame, off the needle and below the half level. The outline lies beyond the band
    there (a tip that grew past the band about the previous outline): the band's measure
    does not stand."""
    height, width = needle_mask.shape
    dark = rays.inside[:, -1] & (rays.ratio[:, -1] < edge.level)
    beyond = ~edge.found & dark
    if not beyond.any():  # the usual case: no ray to look up on the needle
        return beyond
    r_end = rays.r_lo + (rays.n_samples - 1) * rays.step
    xi = _clamp(np.rint(rays.cx + rays.ux * r_end).astype(int), 0, width - 1)
    yi = _clamp(np.rint(rays.cy + rays.uy * r_end).astype(int), 0, height - 1)
    return beyond & ~needle_mask[yi, xi]


@dataclass(frozen=True)
class ExtraRays:
    """Step 5b: edge points of the rays cast into wide gaps of the outline (sharp tips);
    ``clipped``: the outline reaches the frame border along the ray (a tip past it)."""

    theta: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    usable: np.ndarray
    clipped: np.ndarray | None = None


def refine_gaps(
    frame: np.ndarray,
    background: BackgroundModel,
    rays: RaySamples,
    edge: EdgeCrossings,
    rc: RayClasses,
    *,
    max_extra: int = 128,
) -> ExtraRays | None:
    """Step 5b: more rays where neighbouring edge points lie far apart along the outline.

    Rays cast at equal angles sample a pointed tip (a penny-shaped crack seen edge-on)
    sparsely: next to a tip the outline runs nearly along the rays, so two neighbouring
    edge points can lie many ray spacings apart and the tip falls between them. Each gap
    between two usable rays (across at most 3 rejected ones) longer than 2.5 x the
    median spacing (per ray spanned), or where the outline turns by more than 60 deg
    across the gap (a tip between two close points), gets ``ceil(gap / spacing) - 1``
    rays (at least 6 at a sharp turn, at most 15, ``max_extra`` in all) at intermediate
    angles, searched within the gap length of the two radii, at the frame's half level
    and gain. Returns None when no gap is that wide (the usual case: no cost).
    """
    n = rays.n_rays
    ray = np.nonzero(rc.usable)[0]
    if len(ray) < 8:
        return None
    nxt = np.roll(ray, -1)  # the next usable ray
    skipped = (nxt - ray) % n  # 1 for neighbours; more across rejected rays
    # Segment k joins usable point k to the next one; its length is the gap.
    px, py = rc.ex[ray], rc.ey[ray]
    sx, sy = np.roll(px, -1) - px, np.roll(py, -1) - py
    gap = np.hypot(sx, sy)
    spacing = _median(gap)
    if not spacing > 0:
        return None
    # A pointed tip between two points on either side of it leaves a short chord but a
    # sharp turn: the segment after the gap turns by more than 60 deg from the one
    # before it, both long enough (>= 2 px) that the edge noise cannot turn them. However
    # short the chord, the tip may reach far beyond it (a wedge of half-angle a, 9.5 deg
    # at AR 12, reaches chord / (2 tan a), 3 chords).
    s0x, s0y, s1x, s1y = np.roll(sx, 1), np.roll(sy, 1), np.roll(sx, -1), np.roll(sy, -1)
    g0, g1 = np.roll(gap, 1), np.roll(gap, -1)
    sharp = (s0x * s1x + s0y * s1y < 0.5 * g0 * g1) & (g0 >= 2.0) & (g1 >= 2.0) & (gap > 0)
    # Gaps across at most 3 rejected rays (a needle or clipped stretch is a gap the
    # outline measure bridges with the ellipse; rays there would be rejected again).
    wide = (gap > 2.5 * spacing * skipped) & (gap > 3.0)
    wide = np.nonzero((skipped <= 4) & (wide | sharp))[0]
    if not len(wide):
        return None
    # The budget goes to the sharp turns first (tips), then to the longest gaps.
    wide = wide[np.lexsort((-gap[wide], ~sharp[wide]))]
    m = np.minimum(np.maximum(np.ceil(gap[wide] / spacing).astype(int) - 1, 6 * sharp[wide]), 15)
    keep = np.cumsum(m) <= max_extra
    wide, m = wide[keep], m[keep]
    if not len(wide):
        return None
    # The rays need not be at equal angles (arc_length_angles): each gap's own span.
    span = (rays.theta[nxt] - rays.theta[ray]) % (2 * math.pi)
    theta = np.concatenate(
        [rays.theta[ray[i]] + span[i] * np.arange(1, k + 1) / (k + 1)
         for i, k in zip(wide, m, strict=True)]
    )  # fmt: skip
    r_edge = rays.r_lo + edge.idx * rays.step
    r1, r2 = r_edge[ray[wide]], r_edge[nxt[wide]]
    # At a sharp turn the search reaches the apex where the two flanking segments meet.
    det = s0x * s1y - s0y * s1x
    t0 = np.where(np.abs(det) > 1e-9, (sx * s1y - sy * s1x) / np.where(det != 0, det, 1.0), 0.0)
    t0 = np.where(sharp, _clamp(t0, 0.0, 1.0 + (g1 + gap) / np.maximum(g0, 1e-9)), 0.0)
    r_apex = np.hypot(px + t0 * s0x - rays.cx, py + t0 * s0y - rays.cy)[wide]
    lo = np.repeat(np.maximum(np.minimum(r1, r2) - gap[wide] - 4.0, 0.0), m)
    hi = np.repeat(np.maximum(np.maximum(r1, r2), r_apex) + gap[wide] + 4.0, m)
    step = rays.step
    n_samples = int(math.ceil((hi - lo).max() / step)) + 1
    ux, uy = np.cos(theta), np.sin(theta)
    ratio, inside = _ray_ratio(frame, background, rays.cx, rays.cy, ux, uy, lo, n_samples, step)
    ratio /= rays.gain
    ratio[~inside] = 1.0
    rim_level = edge.rim
    idx, found = _outer_crossing(ratio, edge.level, rim=rim_level, contrast=edge.rim_contrast)
    r = lo + idx * step
    ex, ey = rays.cx + ux * r, rays.cy + uy * r
    height, width = frame.shape
    margin = 2.0 / step
    rows = np.arange(len(theta))
    conf = inside[rows, _clamp(np.ceil(idx + 3.0 / step).astype(int), 0, n_samples - 1)]
    in_frame = (ex >= _BORDER_PX) & (ex <= width - 1 - _BORDER_PX)
    in_frame &= (ey >= _BORDER_PX) & (ey <= height - 1 - _BORDER_PX)
    exi = _clamp(np.rint(ex).astype(int), 0, width - 1)
    eyi = _clamp(np.rint(ey).astype(int), 0, height - 1)
    usable = found & conf & in_frame & ~background.needle_mask[eyi, exi]
    usable &= (idx >= margin) & (idx <= n_samples - 1 - margin)
    # As classify_rays: the edge at the border, or the ray leaving the frame in the lens.
    i_last = _clamp(inside.sum(axis=1) - 1, 0, n_samples - 1)
    runs_out = ~inside[:, -1] & ((ratio[rows, i_last] < edge.level) | ~found)
    clipped = (runs_out & ~found) | (found & (~in_frame | ~conf))
    return ExtraRays(theta, ex, ey, usable, clipped)


def edge_width_noise(
    rays: RaySamples, edge: EdgeCrossings, select: np.ndarray
) -> tuple[float, float]:
    """Step 6: median 25-75 % edge width (px) and edge-position noise (px) of the frame.

    The width is searched within +/- 4 px of each edge point (background noise farther
    out is not the edge). The noise is ``sigma_ratio / slope``: ``sigma_ratio`` the robust
    spread over the selected rays of the ratio just outside the edge (past the PSF tail),
    ``slope = 0.54 contrast / width`` that of a Gaussian-blurred step.
    """
    if select.sum() < 6:
        return math.nan, math.nan
    ratio, step, n = rays.ratio, rays.step, rays.n_samples
    rows = np.arange(rays.n_rays)
    rim_level = edge.rim
    contrast = edge.bg_level - rim_level
    half = int(math.ceil(4.0 / step))
    cols = _clamp(np.rint(edge.idx).astype(int)[:, None] + np.arange(-half, half + 1), 0, n - 1)
    window = ratio[rows[:, None], cols]
    (idx25, f25), (idx75, f75) = _outer_crossings(
        window, (rim_level + 0.25 * contrast, rim_level + 0.75 * contrast), rim_level, contrast
    )
    # Along a ray at angle g to the outline's normal the edge is 1 / cos g wider: the width
    # is measured on the normal, from the rays near it when enough are (_OBLIQUE_COS).
    cos = edge.normal_cos if edge.normal_cos is not None else np.ones(rays.n_rays)
    if np.count_nonzero(select & (cos >= _OBLIQUE_COS)) >= 6:
        select = select & (cos >= _OBLIQUE_COS)
    both = select & f25 & f75
    width = _median(((idx75 - idx25) * cos)[both]) * step if both.sum() >= 6 else math.nan
    w = width if math.isfinite(width) else 1.0
    i_out = np.rint(edge.idx + max(4.0, 1.5 * w) / step).astype(int)
    ok = select & (i_out < n)
    if not rays.inside.all():  # else every sample is in the frame
        ok[ok] &= rays.inside[rows[ok], i_out[ok]]
    if ok.sum() < 6 or not contrast > 0:
        return width, math.nan
    out = ratio[rows[ok], i_out[ok]]
    sigma_ratio = MAD_TO_SD * _median(np.abs(out - _median(out)))
    return width, sigma_ratio * max(w, 0.5) / (0.54 * contrast)


@dataclass(frozen=True)
class EdgeProfile:
    """Step 6b: the blurred-lens model fitted to the pooled edge profile of a frame."""

    offset_px: float  # true edge (outer step) relative to the half-level crossings, px
    offset_sd_px: float  # its standard error (linearised covariance), px
    sigma_px: float  # blur sd of the outer step, px
    contrast: float  # background - rim of the unblurred step (ratio units)
    rms: float  # residual RMS of the binned profile (ratio units)
    rim_width_px: float = math.nan  # width of the dark rim before the interior rises, px
    dip_fraction: float = math.nan  # how much of the fitted contrast the profile shows


def _profile_model(x, p):
    """Background, a step down to the rim at ``x0`` blurred by a Gaussian of sd ``s``, and
    a rise to the interior ``d`` further in, blurred alike (x outward, px)."""
    x0, bg, c, s, c_in, d = p
    return bg - c * ndtr((x0 - x) / s) + c_in * ndtr((x0 - d - x) / s)


def _profile_jacobian(x, p):
    """Derivatives of :func:`_profile_model` by its parameters, (len(x), 6)."""
    x0, _, c, s, c_in, d = p
    u, v = (x0 - x) / s, (x0 - d - x) / s
    pu, pv = (
        np.exp(-0.5 * u * u) / math.sqrt(2 * math.pi),
        np.exp(-0.5 * v * v) / math.sqrt(2 * math.pi),
    )
    return np.column_stack([
        (c_in * pv - c * pu) / s, np.ones_like(x), -ndtr(u), (c * pu * u - c_in * pv * v) / s,
        ndtr(v), -c_in * pv / s,
    ])  # fmt: skip


def fit_edge_profile(
    frame: np.ndarray,
    background: BackgroundModel,
    rays: RaySamples,
    edge: EdgeCrossings,
    select: np.ndarray,
    width_px: float,
) -> EdgeProfile | None:
    """Step 6b: where the unblurred edge lies relative to the half-level crossings.

    The half level of step 4 is halfway between the background and the rim sampled a
    fixed depth inside the edge. On a small bubble the dark rim is no wider than the blur
    there (the lens's rim scales with its radius): the rim sample reads too bright (the
    background's tail from outside, the bright interior from inside), the half level lies
    too high and every crossing too far out, by up to a few tenths of a px. The frame is
    sampled anew along the selected rays (near the outline's normal) at the same
    distances from each ray's crossing on the normal, every half pixel from
    ``min(8, 0.6 r)`` px inside to 4.5 px outside; the mean profile over the rays is
    fitted (least squares) by background - rim step + interior step
    (:func:`_profile_model`: edge ``x0``, background, rim contrast, blur sd, interior
    rise and rim width). Returns the fitted ``x0`` and its standard error (the
    linearised covariance, the residual variance of the mean profile), or None when
    fewer than 16 rays qualify or the fit fails. Model no more than the frame needs:
    called only where the rim is not flat (:func:`rim_unresolved`).
    """
    from scipy.optimize import least_squares

    cos = edge.normal_cos if edge.normal_cos is not None else np.ones(rays.n_rays)
    sel = select & (cos >= _OBLIQUE_COS)
    if sel.sum() < 16:
        return None
    rows = np.nonzero(sel)[0]
    r_cross = rays.r_lo[rows] + edge.idx[rows] * rays.step
    x_in = min(8.0, 0.6 * float(np.median(r_cross)))
    xb = np.arange(-x_in, 4.5 + 1e-9, 0.5)
    dist = np.maximum(r_cross[:, None] + xb[None, :] / cos[rows, None], 0.0)
    xs = (rays.cx + rays.ux[rows, None] * dist).astype(np.float32)
    ys = (rays.cy + rays.uy[rows, None] * dist).astype(np.float32)
    height, width = frame.shape
    inside = (xs >= 0) & (xs <= width - 1) & (ys >= 0) & (ys <= height - 1)
    full = inside.all(axis=1)
    if full.sum() < 16:
        return None
    bg_level, c0 = edge.bg_level, max(edge.rim_contrast, 0.02)
    if edge.light is None:
        ratio = _bilinear(frame, xs, ys) / np.maximum(_bilinear(background.image, xs, ys), 1.0)
        ratio = ratio / rays.gain
    else:  # the profile in light (the blur acts on light): the model is fitted there
        ratio = _linear_ratio(frame, background, xs[full], ys[full], rays.gain, edge.light)
        full = np.ones(len(ratio), dtype=bool)
        bg_level = float(edge.light(edge.bg_level))
        c0 = max(bg_level - float(edge.light(edge.rim)), 0.02)
    yb = ratio[full].mean(axis=0)
    s0 = width_px / 1.349 if math.isfinite(width_px) else 1.0
    rim = bg_level - c0
    inner = yb[xb < -0.5 * x_in]
    c_in0 = max(float(inner.mean()) - rim, 0.0) if inner.size else 0.0
    s0 = min(max(s0, 0.4), 3.0)
    p0 = np.array([0.0, bg_level, c0, s0, c_in0,
                   float(_rim_depth_px(np.median(r_cross)))])  # fmt: skip
    lo = np.array([-3.0, bg_level - 0.5, 0.005, 0.3, 0.0, 0.2])
    hi = np.array([3.0, bg_level + 0.5, 2.0, 4.0, 2.0, x_in + 4.0])
    p0 = np.clip(p0, lo + 1e-6, hi - 1e-6)
    try:
        res = least_squares(lambda p: _profile_model(xb, p) - yb, p0, bounds=(lo, hi),
                            jac=lambda p: _profile_jacobian(xb, p),
                            x_scale=np.array([0.2, 0.02, 0.05, 0.2, 0.05, 0.5]))  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not res.success:
        return None
    s2 = float(res.fun @ res.fun) / max(len(yb) - len(p0), 1)
    try:
        cov = np.linalg.pinv(res.jac.T @ res.jac) * s2
    except np.linalg.LinAlgError:
        return None
    x0, _, c, s, c_in, d = res.x
    rms = math.sqrt(float(np.mean(res.fun**2)))
    # No interior rise within the window: the rim is at least as wide as the window.
    rim_width = float(d) if c_in > 0.05 * c else x_in
    sd = math.sqrt(max(float(cov[0, 0]), 0.0))
    dip = (float(res.x[1]) - float(yb.min())) / float(c)
    return EdgeProfile(float(x0), sd, float(s), float(c), rms, rim_width, dip)


def _linear_ratio(frame, background, xs, ys, gain, light: _Light) -> np.ndarray:
    """Light ratio of the frame to the background (x gain) at float32 points: each grey
    level through the transfer, ``g^-1(frame) / g^-1(gain background)``."""
    t = light.transfer
    f = t.light(_bilinear(frame, xs, ys))
    b = t.light(gain * np.maximum(_bilinear(background.image, xs, ys), 1.0))
    return f / np.maximum(b, 1e-6)


def rim_unresolved(
    rays: RaySamples,
    edge: EdgeCrossings,
    select: np.ndarray,
    width_px: float,
    flat_fraction: float = 0.05,
) -> bool:
    """Whether the rim is not flat where step 4 sampled it: the ratio 1.5 blur sd deeper
    (median over the selected rays whose samples reach there) is brighter than the rim
    sample by more than ``flat_fraction`` of the contrast (``rim_flat_fraction``, 0.05:
    a shift of the half level by half of it, ~0.06 edge sd). That is a rim no wider
    than the blur: the interior's rise reaches the rim sample. The blur sd ``s`` is the
    edge width / 1.349. Then the half level is off and :func:`fit_edge_profile` places
    the edge. (A wide edge alone, motion blur on a large bubble, whose rim is flat, is
    not such a case: a Gaussian profile would not describe it.)"""
    if select.sum() < 6:
        return False
    rows = np.nonzero(select)[0]
    step = rays.step
    r_cross = rays.r_lo[rows] + edge.idx[rows] * step
    depth = _rim_depth_px(r_cross)
    i1 = _clamp(np.rint(edge.idx[rows] - depth / step).astype(int), 0, rays.n_samples - 1)
    sigma = width_px / 1.349 if math.isfinite(width_px) else math.nan
    if not math.isfinite(sigma):
        return False
    # Deeper by 1.5 s (within the band; the cheap path's may not reach): the interior's
    # rise, blurred, would reach the rim sample.
    i2 = np.rint(edge.idx[rows] - (depth + 1.5 * sigma) / step).astype(int)
    inb = i2 >= 0
    if inb.sum() < 6:
        return False
    rim1 = _median(rays.ratio[rows[inb], i1[inb]])
    rim2 = _median(rays.ratio[rows[inb], i2[inb]])
    if edge.light is not None:  # compared in light, as the profile is fitted (6b)
        rim1, rim2 = float(edge.light(rim1)), float(edge.light(rim2))
        contrast = float(edge.light(edge.bg_level)) - float(edge.light(edge.rim))
        return bool(rim2 - rim1 > flat_fraction * contrast)
    return bool(rim2 - rim1 > flat_fraction * edge.rim_contrast)


def _ellipse_at(fit: EllipseFit, x: np.ndarray, y: np.ndarray):
    """cos t, sin t, the speed |dr/dt| and the curvature (1/px) of the ellipse at the
    parametric angles t of the points nearest to (x, y)."""
    t0 = math.radians(fit.angle_deg)
    c, s = math.cos(t0), math.sin(t0)
    dx, dy = x - fit.cx_px, y - fit.cy_px
    u, v = dx * c + dy * s, -dx * s + dy * c
    a, b = fit.a_px, fit.b_px
    t = np.arctan2(v / b, u / a)
    ct, st = np.cos(t), np.sin(t)
    speed = np.sqrt((a * st) ** 2 + (b * ct) ** 2)
    return ct, st, speed, a * b / speed**3


def profile_corrected(rays, edge, rc, fit, profile: EdgeProfile) -> RayClasses:
    """Step 6b: the edge points moved along their rays onto the fitted edge: by the
    profile's offset and outward by the blur's curvature bias ``s^2 kappa / 2`` (the half
    level of a blurred curved edge lies inside it; kappa the ellipse's), both on the
    normal, i.e. / cos along a ray."""
    cos = edge.normal_cos if edge.normal_cos is not None else np.ones(rays.n_rays)
    cos = np.maximum(cos, _OBLIQUE_COS)
    kappa = _ellipse_at(fit, rc.ex, rc.ey)[3]
    shift = (profile.offset_px + 0.5 * profile.sigma_px**2 * kappa) / cos
    return replace(rc, ex=rc.ex + rays.ux * shift, ey=rc.ey + rays.uy * shift)


def _polar_spectrum(phi, rad, fit, grid):
    """The untruncated spectrum of :func:`_smooth_polar`'s r(theta) on ``grid``."""
    resid = rad - fit.polar_radius(phi)
    return np.fft.rfft(fit.polar_radius(grid) + np.interp(grid, phi, resid, period=2 * math.pi))


def _smooth_polar(phi, rad, fit, grid, n_keep, full=None):
    """r(theta) on ``grid``: residuals to the ellipse interpolated periodically, added back,
    Fourier-truncated; returns the series' spectrum and the smooth curve. ``full``: the
    untruncated spectrum of these points, already known (:class:`_PolarSeries`)."""
    spec = _polar_spectrum(phi, rad, fit, grid) if full is None else full.copy()
    spec[n_keep + 1 :] = 0.0
    return spec, np.fft.irfft(spec, len(grid))


class _PolarSeries:
    """:func:`_polar_spectrum` of subsets of one set of points (the refits of
    :func:`_fit_series`, :func:`_resolved_harmonics`), each subset's spectrum computed
    once, by the same arithmetic as ``np.interp(grid, phi[f], resid[f], period=2 pi)``
    with the points normalised and sorted once: without ties in the normalised angles
    the sort of any subset is this sort restricted to it, so the interpolation's inputs
    are the same arrays (with a tie: the plain call). The ellipse's radii on the grid are
    computed once per fit, the residuals once (both elementwise)."""

    def __init__(self, phi: np.ndarray, rad: np.ndarray, fit: EllipseFit, grid: np.ndarray):
        self.phi, self.rad, self.fit, self.grid = phi, rad, fit, grid
        period = 2 * math.pi
        xp = np.asarray(phi, dtype=np.float64) % period
        self.order = np.argsort(xp)
        self.xs = xp[self.order]
        self.sorted = bool(np.all(self.xs[1:] > self.xs[:-1]))
        self.resid = (rad - fit.polar_radius(phi))[self.order]
        self.x = np.asarray(grid, dtype=np.float64) % period
        cache = fit.__dict__.setdefault("_grid_radius", {})  # frozen: not via setattr
        key = (len(grid), grid.tobytes()) if grid is not _angle_grid(len(grid))[0] else len(grid)
        if key not in cache:
            cache[key] = fit.polar_radius(grid)
        self.r_grid = cache[key]
        self._spectra: dict[bytes, np.ndarray] = {}

    def spectrum(self, fitted: np.ndarray) -> np.ndarray:
        """The untruncated spectrum of the points ``fitted`` (read-only)."""
        key = fitted.tobytes()
        full = self._spectra.get(key)
        if full is not None:
            return full
        if not self.sorted:
            full = _polar_spectrum(self.phi[fitted], self.rad[fitted], self.fit, self.grid)
        else:
            m = fitted[self.order]
            xp, fp = self.xs[m], self.resid[m]
            period = 2 * math.pi
            xp = np.concatenate((xp[-1:] - period, xp, xp[0:1] + period))
            fp = np.concatenate((fp[-1:], fp, fp[0:1]))
            full = np.fft.rfft(self.r_grid + np.interp(self.x, xp, fp))
        full.flags.writeable = False
        self._spectra[key] = full
        return full


def _run_lengths(values: np.ndarray) -> np.ndarray:
    """Length of the cyclic run of equal values each element belongs to."""
    n = len(values)
    change = np.nonzero(values != np.roll(values, 1))[0]
    if not len(change):
        return np.full(n, n)
    rolled = np.roll(values, -change[0])
    ids = np.cumsum(np.r_[True, rolled[1:] != rolled[:-1]]) - 1
    return np.roll(np.bincount(ids)[ids], change[0])


def outline_area_perimeter(
    fit: EllipseFit,
    theta_rays: np.ndarray,
    ex: np.ndarray,
    ey: np.ndarray,
    usable: np.ndarray,
    n_harmonics: int,
    *,
    n_grid: int | None = None,
    noise_px: float = math.nan,
) -> tuple[float, float, float, PolarOutline, np.ndarray, bool]:
    """Step 8: A (px^2), P (px), jitter (px), the polar outline, outline points, and
    whether any point lay off the series.

    The usable points (ray angles ``theta_rays``, cast from about the ellipse centre) are
    re-expressed about the ellipse centre as residuals to the ellipse, interpolated
    periodically over gaps (needle, rejected rays) on a grid of ``n_grid`` angles and
    added back; that r(theta) keeps its first ``min(n_harmonics, n_grid / 4)`` harmonics
    (the series). The jitter is the robust RMS of the points about it.

    Points farther than ``max(4 jitter, 0.25 px)`` from the series are of two kinds. A
    run of at least 3 neighbours on the same side is a feature the series cannot carry
    (a pointed tip, a cusp between lobes) when one of its points lies beyond 8 x the
    noise; an isolated one is an outlier (a speck, a
    spurious crossing) and is dropped. The series is refitted without both. With no
    feature, A and P are those of the series. With one, the outline is the curve through
    the points themselves (ellipse + linearly interpolated residual, so the tips stay
    sharp and gaps follow the ellipse), its jitter is the robust spread of the radial
    second differences of neighbouring points, and its perimeter is corrected for the
    edge noise: each segment between neighbouring points is lengthened on average by
    ``noise^2 / length`` (``noise = min(noise_px, jitter)``). Returns also the mask of
    the points kept, and whether any point lay off the series (then sharp tips may fall
    between the rays: :func:`refine_gaps`).
    """
    n = int(n_grid or len(theta_rays))
    cx, cy = fit.cx_px, fit.cy_px
    index = np.nonzero(usable)[0]
    index = index[np.argsort(np.asarray(theta_rays)[index] % (2 * math.pi), kind="stable")]
    phi = np.arctan2(ey[index] - cy, ex[index] - cx) % (2 * math.pi)
    rad = np.hypot(ex[index] - cx, ey[index] - cy)
    grid = _angle_grid(n)[0]
    n_keep = min(n_harmonics, n // 4)
    series = _PolarSeries(phi, rad, fit, grid)
    spec, r_s, jitter, side, keep, feature = _fit_series(phi, rad, fit, grid, n_keep, noise_px,
                                                         series)  # fmt: skip
    scatter = max(jitter, noise_px) if math.isfinite(noise_px) else jitter
    more = _resolved_harmonics(phi, rad, fit, grid, n_keep, scatter, keep & ~feature, series)
    if more > n_keep and not feature.any():
        spec, r_s, jitter, side, keep, feature = _fit_series(phi, rad, fit, grid, more,
                                                             noise_px, series)  # fmt: skip
    kept = np.zeros(len(usable), dtype=bool)
    kept[index[keep]] = True
    irregular = bool(np.any(side != 0))
    if not feature.any():
        k = np.arange(len(spec))
        dr = np.fft.irfft(1j * k * spec, n)
        dtheta = 2 * math.pi / n
        area = 0.5 * float(np.sum(r_s**2)) * dtheta
        perim = float(np.sum(np.sqrt(r_s**2 + dr**2))) * dtheta
        return area, perim, jitter, PolarOutline(cx, cy, r_s, float(r_s.max())), kept, irregular
    area, perim, jitter, outline = _feature_outline(phi[keep], rad[keep], fit, grid, noise_px)
    return area, perim, jitter, outline, kept, True


def _resolved_harmonics(phi, rad, fit, grid, n_keep, noise_px, fitted, series=None) -> int:
    """Harmonics the series needs: ``n_keep``, or more (up to a quarter of the grid) where
    the outline's spectrum above ``n_keep`` carries perimeter that matters.

    A folded or finely rough outline carries structure past the configured harmonics; cut
    there, its perimeter is short (7 narrow folds of 5 % of R: R_eff +0.2-0.6 % at 24
    harmonics). ``noise_px`` is the points' scatter: the larger of the frame's edge noise
    and the robust jitter about the configured series (a fold's few points do not move
    a median). With N points of that noise a harmonic's amplitude from noise alone is
    Rayleigh with scale ``s = noise sqrt(2 / N)`` (mean square 2 s^2). Harmonic k of
    amplitude a_k adds k^2 a_k^2 / (4 R^2) to P / P; the harmonics beyond ``n_keep`` are
    kept when their perimeter less the noise's expectation exceeds the relative standard
    error the edge noise leaves on R_eff, ``noise / (R sqrt N)``: then up to the highest
    one beyond 4 s (chance exp(-8) ~ 3e-4 per harmonic from noise alone). Returns
    ``n_keep`` when the noise was not measured.
    """
    n_max = len(grid) // 4
    n_pts = int(np.count_nonzero(fitted))
    if n_max <= n_keep or not (math.isfinite(noise_px) and noise_px > 0) or n_pts < 2 * n_max:
        return n_keep
    # (the harmonics up to n_max: those of the untruncated spectrum; ``series``: the same)
    if series is not None:
        spec = series.spectrum(fitted)
    else:
        spec = _polar_spectrum(phi[fitted], rad[fitted], fit, grid)
    amp = 2.0 * np.abs(spec[n_keep + 1 : n_max + 1]) / len(grid)
    k = np.arange(n_keep + 1, n_max + 1)
    scale = noise_px * math.sqrt(2.0 / n_pts)
    radius = math.sqrt(fit.a_px * fit.b_px)
    excess = float(np.sum(k**2 * (amp**2 - 2.0 * scale**2))) / (4.0 * radius**2)
    if not excess > noise_px / (radius * math.sqrt(n_pts)):
        return n_keep
    above = np.nonzero(amp > 4.0 * scale)[0]
    return n_keep + int(above[-1]) + 1 if len(above) else n_keep


def _fit_series(phi, rad, fit, grid, n_keep, noise_px, series=None):
    """The series of :func:`outline_area_perimeter`, refitted (at most 3 times) without
    the outliers and features.

    Returns the last fit's spectrum, r(grid), jitter and side of each point (+1 outside
    the band about the series, -1 inside it, 0 within it), and the masks of the points
    kept and of the feature points.
    """
    keep = np.ones(len(phi), dtype=bool)
    feature = np.zeros(len(phi), dtype=bool)
    for _ in range(3):
        fitted = keep & ~feature
        if series is not None:  # the same spectrum, each subset's once
            spec, r_s = _smooth_polar(None, None, fit, grid, n_keep, series.spectrum(fitted))
        else:
            spec, r_s = _smooth_polar(phi[fitted], rad[fitted], fit, grid, n_keep)
        if grid is _angle_grid(len(grid))[0]:  # (outline_area_perimeter's)
            dev = rad - _interp_on_grid(phi, r_s)
        else:
            dev = rad - np.interp(phi, grid, r_s, period=2 * math.pi)
        centre = _median(dev[fitted])
        jitter = MAD_TO_SD * _median(np.abs(dev[fitted] - centre))
        side = np.sign(dev - centre) * (np.abs(dev - centre) > max(4.0 * jitter, 0.25))
        if not feature.any() and jitter > 4.0 * (noise_px if math.isfinite(noise_px) else 0.0):
            local = _neighbour_deviation(phi, rad)
            noise = max(local[1], noise_px if math.isfinite(noise_px) else 0.0)
            if jitter > 4.0 * noise:
                # The series misses what neighbouring points agree on (a thin lens with
                # tips, where r(theta) is steep over most of the outline): the whole
                # outline is a feature, less its spikes.
                spike = _spikes(local[0], local[2], max(8.0 * noise, 0.25))
                return spec, r_s, jitter, np.where(side == 0, 1, side), ~spike, ~spike
        long_run = np.zeros(len(side), dtype=bool)
        if np.count_nonzero(side) >= 3:
            long_run = (_run_lengths(side) >= 3) & (side != 0)
        # A feature stands out of the noise: some point of its run lies beyond 8 x the
        # noise (a tip lies pixels outside the series; a run of noise does not).
        floor = 8.0 * max(jitter, noise_px if math.isfinite(noise_px) else 0.0)
        if long_run.any():
            run_id = np.cumsum(np.r_[True, long_run[1:] != long_run[:-1]])
            big = np.abs(dev - centre) > floor
            strong = np.zeros_like(long_run)
            for r in np.unique(run_id[long_run]):
                sel = run_id == r
                strong[sel] = big[sel].any()
            long_run &= strong
        new_feature, new_keep = long_run, (side == 0) | long_run
        if new_keep.sum() - new_feature.sum() < 6:
            break
        if (new_keep == keep).all() and (new_feature == feature).all():
            break
        keep, feature = new_keep, new_feature
    return spec, r_s, jitter, side, keep, feature


def _neighbour_deviation(phi: np.ndarray, rad: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Signed distance (px, outward positive) of each point from the chord through its two
    neighbours in angle, the edge noise it implies (robust spread / sqrt(1.5)) and the
    points' order in angle.

    Measured across the outline, not along the rays: a ray meeting the outline at a
    grazing angle (next to a tip) moves its point by the noise over the cosine, but not
    off the line of its neighbours. On a smooth or straight stretch the distance is the
    noise; a sharp tip gives one large value, a spike (speck, stray crossing) a large
    value flanked by two of half its size and the other sign.
    """
    o = np.argsort(phi, kind="stable")
    x, y = rad[o] * np.cos(phi[o]), rad[o] * np.sin(phi[o])
    ax, ay, bx, by = np.roll(x, 1), np.roll(y, 1), np.roll(x, -1), np.roll(y, -1)
    cx, cy = bx - ax, by - ay
    d_sorted = (cx * (y - ay) - cy * (x - ax)) / np.maximum(np.hypot(cx, cy), 1e-9)
    d_sorted = -d_sorted  # counter-clockwise order: the cross product is negative outside
    noise = MAD_TO_SD * _median(np.abs(d_sorted - _median(d_sorted))) / math.sqrt(1.5)
    d = np.empty_like(d_sorted)
    d[o] = d_sorted
    return d, noise, o


def _spikes(dev: np.ndarray, order: np.ndarray, limit: float) -> np.ndarray:
    """Points beyond ``limit`` from their neighbours' chord (``dev`` of
    :func:`_neighbour_deviation`, ``order`` its angle order) whose two neighbours lie at
    least a quarter as far on the other side: a single-point spike, not a tip."""
    d = dev[order]
    prev, nxt = np.roll(d, 1), np.roll(d, -1)
    quarter = 0.25 * d * d
    spike = np.empty(len(d), dtype=bool)
    spike[order] = (np.abs(d) > limit) & (prev * d < -quarter) & (nxt * d < -quarter)
    return spike


def _bridge_gaps(p_k: np.ndarray, r_k: np.ndarray, ang: np.ndarray, r_all: np.ndarray) -> None:
    """Bridge the gaps between the points of a feature outline (``p_k``, ``r_k``, sorted
    by angle) along the outline's own direction at both ends, in place on ``r_all``
    (the outline at the angles ``ang``).

    A gap (a chord over 4 x the median and 3 px: the needle, rejected rays) was bridged
    by the ellipse plus a residual linear in angle; where the ellipse is not the outline's
    shape (a thin lens: its flank hidden by a needle lying along it) that bulges by
    percents of the area. Instead a cubic Hermite curve leaves each end along the chord
    of the two points before it (after it), with tangents of the length of the circular
    arc those directions imply: a straight flank stays straight, a circular arc stays
    one (0.3 % of its radius off over 60 deg). Gaps whose ends turn by more than 60 deg
    (a tip or cusp may hide there) or whose bridge does not run on in angle keep the
    ellipse.
    """
    n = len(p_k)
    x, y = r_k * np.cos(p_k), r_k * np.sin(p_k)
    seg = np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y)
    for i in np.nonzero((seg > 4.0 * _median(seg)) & (seg > 3.0))[0]:
        j, i_b, j_a = (i + 1) % n, (i - 2) % n, (i + 3) % n
        d0 = np.array([x[i] - x[i_b], y[i] - y[i_b]])
        d1 = np.array([x[j_a] - x[j], y[j_a] - y[j]])
        n0, n1 = float(np.hypot(*d0)), float(np.hypot(*d1))
        if not (0 < n0 < seg[i] and 0 < n1 < seg[i]):
            continue  # the neighbours are gaps too
        d0, d1 = d0 / n0, d1 / n1
        turn = math.acos(max(-1.0, min(1.0, float(d0 @ d1))))
        if turn > math.pi / 3:
            continue  # a tip or a cusp may hide in the gap: no curve of two ends knows it
        m = seg[i] * (0.5 * turn / math.sin(0.5 * turn) if turn > 1e-6 else 1.0)
        t = np.linspace(0.0, 1.0, max(8, int(math.ceil(seg[i]))))[:, None]
        h = ((2 * t**3 - 3 * t**2 + 1) * np.array([x[i], y[i]]) + (t**3 - 2 * t**2 + t) * m * d0
             + (-2 * t**3 + 3 * t**2) * np.array([x[j], y[j]]) + (t**3 - t**2) * m * d1)  # fmt: skip
        rel = np.unwrap(np.arctan2(h[:, 1], h[:, 0]) - p_k[i])
        th = p_k[i] + rel - 2 * math.pi * round(rel[0] / (2 * math.pi))
        span = (p_k[j] - p_k[i]) % (2 * math.pi)
        if not (np.all(np.diff(th) > 0) and abs(th[-1] - th[0] - span) < 1e-6):
            continue
        inside = ((ang - p_k[i]) % (2 * math.pi) > 0) & ((ang - p_k[i]) % (2 * math.pi) < span)
        a_rel = p_k[i] + (ang[inside] - p_k[i]) % (2 * math.pi)
        r_all[inside] = np.interp(a_rel, th, np.hypot(h[:, 0], h[:, 1]))


def _feature_outline(phi_kept, rad_kept, fit, grid, noise_px):
    """The outline through the kept points themselves, for an outline with a feature
    (:func:`outline_area_perimeter`): area, perimeter, jitter and the polar outline."""
    cx, cy = fit.cx_px, fit.cy_px
    o = np.argsort(phi_kept)
    p_k, r_k = phi_kept[o], rad_kept[o]
    # The series does not describe this outline: its jitter is measured about the
    # neighbours instead (radius minus the chord of its two neighbours in angle, in the
    # order the outline below follows; variance ~1.5 noise^2).
    p_prev, p_next = np.roll(p_k, 1), np.roll(p_k, -1)
    span = (p_next - p_prev) % (2 * math.pi)
    w = ((p_k - p_prev) % (2 * math.pi)) / np.where(span > 0, span, 1.0)
    d2 = r_k - ((1.0 - w) * np.roll(r_k, 1) + w * np.roll(r_k, -1))
    jitter = MAD_TO_SD * _median(np.abs(d2 - _median(d2))) / math.sqrt(1.5)
    resid = r_k - fit.polar_radius(p_k)
    ang = np.sort(np.concatenate([grid, p_k]))
    r_all = fit.polar_radius(ang) + np.interp(ang, p_k, resid, period=2 * math.pi)
    _bridge_gaps(p_k, r_k, ang, r_all)
    x, y = r_all * np.cos(ang), r_all * np.sin(ang)
    area = _polygon_area(x, y)
    perim = _polygon_perimeter(x, y)
    noise = min(v for v in (noise_px, jitter, math.inf) if math.isfinite(v))
    if math.isfinite(noise) and noise > 0:
        xk, yk = r_k * np.cos(p_k), r_k * np.sin(p_k)
        seg = np.hypot(np.roll(xk, -1) - xk, np.roll(yk, -1) - yk)
        perim -= noise**2 * float(np.sum(1.0 / np.maximum(seg, 4.0 * noise)))
    # The prior of the next frame keeps the points' own angles (the tips between grid
    # angles) and is marked a feature outline (rays along its arc length, sample_rays).
    outline = PolarOutline(cx, cy, r_all, float(r_all.max()), theta_rad=ang, feature=True)
    return area, perim, jitter, outline


def _half_crossings(image, ox, oy, ss, cx, cy, phi, r, t):
    """Outermost downward crossing of 1/2 of ``image`` (a patch supersampled ``ss`` x from
    origin (ox, oy), px) along the rays from (cx, cy) at angles ``phi``, searched at
    ``r + t``; the crossing's distance from ``r`` (px, NaN where none)."""
    d = r[:, None] + t[None, :]
    x = cx + np.cos(phi)[:, None] * d
    y = cy + np.sin(phi)[:, None] * d
    v = _bilinear(image, ((x - ox + 0.5) * ss - 0.5).astype(np.float32),
                  ((y - oy + 0.5) * ss - 0.5).astype(np.float32))  # fmt: skip
    above = v >= 0.5
    down = above[:, :-1] & ~above[:, 1:]
    n = down.shape[1]
    last = n - 1 - np.argmax(down[:, ::-1], axis=1)
    rows = np.arange(len(r))
    found = down[rows, last]
    v0, v1 = v[rows, last], v[rows, last + 1]
    frac = (v0 - 0.5) / np.where(v0 != v1, v0 - v1, 1.0)
    dt = t[1] - t[0]
    return np.where(found, t[last] + frac * dt, np.nan)


_BLUR_BLOCK = 32  # side (px of the supersampled patch) of the blocks _blur_where blurs


def _sampled_blocks(shape, ox, oy, ss, cx, cy, phi, r, t) -> np.ndarray:
    """Which ``_BLUR_BLOCK``-square blocks of a patch :func:`_half_crossings` reads (the
    pixels about each sample, 2 px of slack for the remap's rounding), as a bool grid:
    from every 8th sample along the rays and the last (each ray's samples lie on a line,
    consecutive ones ``ss`` x the step of ``t`` apart), with that much more slack."""
    tt = np.r_[t[::8], t[-1:]]
    d = r[:, None] + tt[None, :]
    xs = ((cx + np.cos(phi)[:, None] * d - ox + 0.5) * ss - 0.5).reshape(-1)
    ys = ((cy + np.sin(phi)[:, None] * d - oy + 0.5) * ss - 0.5).reshape(-1)
    h, w = shape
    b = _BLUR_BLOCK
    gap = 8.0 * ss * float(t[1] - t[0]) if len(t) > 1 else 0.0
    need = np.zeros((-(-h // b), -(-w // b)), dtype=bool)
    for dx in (-2.0 - gap, 3.0 + gap):
        for dy in (-2.0 - gap, 3.0 + gap):
            bx = np.clip(np.floor(xs + dx), 0, w - 1).astype(np.intp) // b
            by = np.clip(np.floor(ys + dy), 0, h - 1).astype(np.intp) // b
            need[by, bx] = True
    return need


def _blur_where(image: np.ndarray, sigma: float, need: np.ndarray) -> np.ndarray:
    """``cv2.GaussianBlur(image, (0, 0), sigma)`` on the blocks ``need`` marks (zero
    elsewhere): each run of blocks along a block row is blurred with a margin of the
    kernel's reach (OpenCV's kernel size for float images, ``8 sigma + 1``), and with the
    patch's own border where it reaches it, so its pixels see the inputs the whole
    patch's blur gives them, and from a column that is a multiple of 64 to one (or to the
    patch's right edge), so that OpenCV's vector loop and its scalar tail meet each
    column as in the whole patch (a run ending at the edge otherwise differs there by an
    ulp)."""
    h, w = image.shape
    b = _BLUR_BLOCK
    if need.mean() > 0.5:  # most of the patch: at once
        return cv2.GaussianBlur(image, (0, 0), sigma)
    m = (int(round(sigma * 8 + 1)) | 1) // 2 + 2
    g = max(1, -(-4 * m // b))  # block rows per strip: its margins at most half of it
    out = np.zeros_like(image)
    for s0 in range(0, need.shape[0], g):
        row = need[s0 : s0 + g].any(axis=0)
        if not row.any():
            continue
        edges = np.flatnonzero(np.diff(np.r_[0, row.view(np.int8), 0]))
        y0, y1 = s0 * b, min(h, (s0 + g) * b)
        ya, yb = max(0, y0 - m), min(h, y1 + m)
        for k0, k1 in zip(edges[::2], edges[1::2], strict=True):
            x0, x1 = k0 * b, min(w, k1 * b)
            # Columns from and to multiples of 64 (or the patch's edge): the row filter's
            # vector chunks and its tail fall on the same columns as in the whole patch.
            xa, xb = max(0, (x0 - m) // 64 * 64), min(w, -(-(x1 + m) // 64) * 64)
            part = cv2.GaussianBlur(image[ya:yb, xa:xb], (0, 0), sigma)
            out[y0:y1, x0:x1] = part[y0 - ya : y1 - ya, x0 - xa : x1 - xa]
    return out


def _blur_turning(x: np.ndarray, y: np.ndarray, reach_px: float):
    """The turning (rad) of a closed polygon over the arc ``+-reach_px`` about each vertex,
    its tangent taken at the blur's scale (the chord over ``+-reach_px / 2`` of arc: the
    points' jitter at a spacing finer than the blur does not turn it), each vertex's arc
    position and the perimeter (px)."""
    seg = np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y)
    s = np.r_[0.0, np.cumsum(seg)]
    perim = float(s[-1])
    sv = s[:-1]
    xs, ys = np.r_[x, x[:1]], np.r_[y, y[:1]]

    def at(u):  # the polygon at arc positions u (periodic)
        u = u % perim
        return np.interp(u, s, xs), np.interp(u, s, ys)

    def tangent(u):
        xa, ya = at(u - 0.5 * reach_px)
        xb, yb = at(u + 0.5 * reach_px)
        return xb - xa, yb - ya

    tx0, ty0 = tangent(sv - reach_px)
    tx1, ty1 = tangent(sv)
    tx2, ty2 = tangent(sv + reach_px)
    # In two halves, each less than pi: a tip turns by up to ~pi within the reach.
    turn = (np.arctan2(tx0 * ty1 - ty0 * tx1, tx0 * tx1 + ty0 * ty1)
            + np.arctan2(tx1 * ty2 - ty1 * tx2, tx1 * tx2 + ty1 * ty2))  # fmt: skip
    return turn, sv, perim


def _tip_windows(turn, arc, perim, reach_px, tip_turn) -> list[np.ndarray]:
    """Runs of vertices (index arrays, in order, wrapping) within ``2 reach_px`` of arc
    of a vertex whose turning over ``+-reach_px`` exceeds ``tip_turn`` (rad)."""
    tip = np.abs(turn) > tip_turn
    if not tip.any():
        return []
    n = len(turn)
    a = arc[tip]
    # Distance in arc (periodic) from each vertex to the nearest tip vertex.
    k = np.searchsorted(a, arc)
    lo, hi = a[(k - 1) % len(a)], a[k % len(a)]
    dist = np.minimum(np.abs((arc - lo + perim / 2) % perim - perim / 2),
                      np.abs((hi - arc + perim / 2) % perim - perim / 2))  # fmt: skip
    win = dist <= 2.0 * reach_px
    if win.all():
        return [np.arange(n)]
    # Runs of True, rotated so that none wraps.
    first = int(np.argmin(win))  # a vertex outside every window
    idx = (np.arange(n) + first) % n
    w = win[idx]
    edges = np.flatnonzero(np.diff(np.r_[0, w.view(np.int8), 0]))
    return [idx[k0:k1] for k0, k1 in zip(edges[::2], edges[1::2], strict=True)]


def deblurred_outline(
    outline: PolarOutline, sigma_px: float, n_iter: int = 3, tip_curvature: float = 0.2
) -> PolarOutline:
    """The outline whose blurred image crosses half its contrast where ``outline`` lies.

    The half-level outline of a shape blurred by a Gaussian of sd ``s`` lies inside the
    shape by ``s^2 kappa / 2`` where it is gently curved (``kappa s`` <= ``tip_curvature``,
    the mean curvature over +-2 s of arc: a disc of that curvature has its half level
    there to within 1.7 % of the shift, 0.002 s), and far more at a sharp tip: the blur
    rounds the last few px of a tip of half-angle ~10 deg (a penny crack seen edge on),
    and A and P of the measured outline miss them. Gently curved stretches (a circle, a
    fold of a rough outline) move out by ``s^2 kappa / 2`` along their normal. About each
    tip (every vertex within 4 s of arc of one) a forward model, for any shape: the
    candidate outline (the measured one, shifted as above away from the tips) is filled
    at 4 x 4 sub-pixels (anti-aliased) in a patch covering that stretch's rays and the
    blur's reach, blurred by ``s`` (the edge width measured in the frame), and its half
    crossings found along the same rays from the centre; each vertex of the stretch is
    then put where the measured radius plus the offset the model predicts there places
    it (a fixed-point iteration, ``n_iter`` times). The offsets are taken against the
    same fill blurred by a quarter pixel, so that the fill's own rasterisation cancels.
    """
    if not (math.isfinite(sigma_px) and sigma_px > 0) or outline.theta_rad is None:
        return outline
    ss = 4
    cx, cy, phi = outline.cx_px, outline.cy_px, outline.theta_rad
    r_meas = outline.r_px
    x, y = r_meas * np.cos(phi), r_meas * np.sin(phi)
    reach = 2.0 * sigma_px
    turn, arc, perim = _blur_turning(x, y, reach)
    if not (math.isfinite(perim) and perim > 0):
        return outline
    # Gently curved: the shift s^2 kappa / 2 along the normal, radially 1 / cos of the
    # angle between ray and normal (bounded: where the ray runs along the outline the
    # tip's forward model applies).
    kappa = turn / (2.0 * reach)
    # Outward normals (the angles increase: counter-clockwise in x, y).
    nx, ny = np.roll(y, -1) - np.roll(y, 1), np.roll(x, 1) - np.roll(x, -1)
    nn = np.hypot(nx, ny)
    cos_b = (nx * np.cos(phi) + ny * np.sin(phi)) / np.where(nn > 0, nn, 1.0)
    r_lin = r_meas + 0.5 * sigma_px**2 * kappa / np.maximum(cos_b, 0.25)
    r = np.maximum(r_lin, 0.0)
    pad = 4.0 * sigma_px + 3.0
    t = np.arange(-pad, pad + 1e-9, 0.05)
    margin = 4.0 * sigma_px + 2.0  # the wide blur's reach (px) and the remap's neighbours
    for win in _tip_windows(turn, arc, perim, reach, 2.0 * reach * tip_curvature / sigma_px):
        pw, rw = phi[win], r_meas[win]
        r_try = r.copy()
        ok = True
        for _ in range(n_iter):
            xs, ys = cx + r_try * np.cos(phi), cy + r_try * np.sin(phi)
            rr = r_try[win]
            lo_x = cx + np.cos(pw) * (rr + t[0])
            hi_x = cx + np.cos(pw) * (rr + t[-1])
            lo_y = cy + np.sin(pw) * (rr + t[0])
            hi_y = cy + np.sin(pw) * (rr + t[-1])
            ox = math.floor(min(lo_x.min(), hi_x.min()) - margin)
            oy = math.floor(min(lo_y.min(), hi_y.min()) - margin)
            w = int(math.ceil(max(lo_x.max(), hi_x.max()) + margin)) - ox + 1
            h = int(math.ceil(max(lo_y.max(), hi_y.max()) + margin)) - oy + 1
            if w * h * ss * ss > 4e6:  # larger than any tip needs: leave it
                ok = False
                break
            mask = np.zeros((h * ss, w * ss), np.float32)
            pts = np.rint(np.column_stack([(xs - ox + 0.5) * ss - 0.5, (ys - oy + 0.5) * ss - 0.5])
                          * 16).astype(np.int32)  # fmt: skip
            cv2.fillPoly(mask, [pts], 1.0, cv2.LINE_AA, 4)
            # Both blurs only where the rays read them (a band about the outline; the rest
            # of the patch is its flat inside and outside): the same values there.
            sharp = cv2.GaussianBlur(mask, (0, 0), 0.25 * ss)
            need = _sampled_blocks(mask.shape, ox, oy, ss, cx, cy, pw, rr, t)
            blurred = _blur_where(mask, math.sqrt(max(sigma_px**2 - 0.0625, 1e-4)) * ss, need)
            c0 = _half_crossings(sharp, ox, oy, ss, cx, cy, pw, rr, t)
            c1 = _half_crossings(blurred, ox, oy, ss, cx, cy, pw, rr, t)
            offset = c1 - c0
            if not np.isfinite(offset).all():
                ok = False
                break
            r_try[win] = np.maximum(rw - offset, 0.0)
        if ok:
            r = r_try
    return replace(outline, r_px=r, a_px=float(r.max()))


def judge_outline(
    *,
    coverage: float,
    n_used: int,
    edge_width_px: float,
    semi_minor_px: float,
    jitter_px: float,
    edge_noise_px: float,
    radius_px: float,
    implausible: bool,
    options: SegmentOptions,
    profile: EdgeProfile | None = None,
) -> tuple[list[str], bool]:
    """Step 10: reasons the outline is not reliable, and whether the outline is lost.

    Lost (the bubble is gone or broken up, for the collapse) means too few rays saw the
    edge or the points do not form one smooth outline; a blurred or small outline is
    unreliable but still there. Where the edge was placed by the fitted profile (step 6b)
    the blur's bias is modelled: the edge width is then judged against
    ``max_edge_width_px`` alone (the tracker keeps the plain limit where the bubble grew
    by more than the edge width since the last frame: ``_motion_blur_check``) and the
    edge offset's standard error against ``max_clipped_r_eff_sd_fraction`` of the radius
    (R_eff moves with it).
    """
    reasons, lost = [], False
    if coverage < options.min_coverage or n_used < 8:
        reasons.append(f"edge found on {coverage:.0%} of the rays that could see it")
        lost = True
    noise = edge_noise_px if math.isfinite(edge_noise_px) else 0.0
    jitter_limit = max(options.max_jitter_noise * noise, options.max_jitter_fraction * radius_px)
    if not jitter_px <= jitter_limit:
        reasons.append(f"outline jitter {jitter_px:.2f} px > {jitter_limit:.2f} px")
        lost = True
    if implausible:
        reasons.append("implausible outline")
        lost = True
    if semi_minor_px < options.min_semi_minor_px:
        reasons.append(f"too small (b = {semi_minor_px:.1f} px < {options.min_semi_minor_px})")
    if profile is not None:
        width_limit = options.max_edge_width_px
        sd_limit = options.max_clipped_r_eff_sd_fraction * radius_px
        if not profile.offset_sd_px <= sd_limit:
            reasons.append(
                f"edge profile uncertain (offset sd {profile.offset_sd_px:.2f} px > {sd_limit:.2f})"
            )
    else:
        width_limit = _plain_width_limit(semi_minor_px, options)
    if edge_width_px > width_limit:
        reasons.append(f"edge width {edge_width_px:.1f} px > {width_limit:.1f} (blurred)")
    return reasons, lost


def _plain_width_limit(semi_minor_px: float, options: SegmentOptions) -> float:
    """The edge width (px) above which an outline is blurred beyond measure (motion
    blur): ``max_edge_width_fraction`` of b, at least 1.5 px, at most
    ``max_edge_width_px``."""
    return max(min(options.max_edge_width_px, options.max_edge_width_fraction * semi_minor_px), 1.5)


def judge_ellipse(
    fit: EllipseFit, *, edge_noise_px: float, radius_px: float, options: SegmentOptions
) -> bool:
    """Step 10: the ellipse describes the outline when its residual is what the edge noise
    of this frame, or a small fraction of the radius, explains."""
    noise = edge_noise_px if math.isfinite(edge_noise_px) else 0.0
    limit = max(
        options.max_ellipse_residual_noise * noise,
        options.max_ellipse_residual_fraction * radius_px,
    )
    return fit.residual_px <= limit


def fit_circle(points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Least-squares circle (``skimage.measure.CircleModel``): (cx, cy, r), the linearised
    covariance ``s^2 (J^T J)^-1`` of the distances (``s^2`` the residual variance) and the
    RMS residual; None when the points do not determine a circle."""
    from skimage.measure import CircleModel

    if len(points_xy) < 4:
        return None
    if hasattr(CircleModel, "from_estimate"):  # scikit-image >= 0.26
        model = CircleModel.from_estimate(points_xy)
        if not model:
            return None
        p = np.array([*model.center, model.radius], dtype=np.float64)
    else:  # pragma: no cover - older scikit-image
        model = CircleModel()
        if not model.estimate(points_xy):
            return None
        p = np.asarray(model.params, dtype=np.float64)
    if not (np.isfinite(p).all() and p[2] > 0):
        return None
    x, y = points_xy[:, 0], points_xy[:, 1]
    dx, dy = x - p[0], y - p[1]
    d = np.maximum(np.hypot(dx, dy), 1e-12)
    res = d - p[2]
    jac = np.column_stack([-dx / d, -dy / d, -np.ones_like(d)])
    s2 = float(res @ res) / max(len(x) - 3, 1)
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    return p, cov, math.sqrt(float(np.mean(res**2)))


def _ellipse_distance(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """First-order geometric distance of points to the ellipse (cx, cy, a, b, theta)."""
    cx, cy, a, b, t = p
    c, s = math.cos(t), math.sin(t)
    u = (x - cx) * c + (y - cy) * s
    v = -(x - cx) * s + (y - cy) * c
    rho = np.sqrt((u / a) ** 2 + (v / b) ** 2)
    grad = np.sqrt((u / a**2) ** 2 + (v / b**2) ** 2)
    return (rho - 1.0) * rho / np.maximum(grad, 1e-12)


def ellipse_covariance(fit: EllipseFit, points_xy: np.ndarray) -> np.ndarray:
    """Linearised covariance of (cx, cy, a, b, theta) of an ellipse fitted to ``points_xy``.

    Numerical Jacobian of the geometric distance; ``s^2 (J^T J)^-1`` with ``s^2`` the
    residual variance (so roughness counts as noise, as it should for the arc's support).
    """
    x, y = points_xy[:, 0], points_xy[:, 1]
    p0 = np.array([fit.cx_px, fit.cy_px, fit.a_px, fit.b_px, math.radians(fit.angle_deg)])
    hs = np.array([1e-4 * fit.a_px] * 4 + [1e-5])
    jac = np.empty((len(x), 5))
    for j in range(5):
        dp = np.zeros(5)
        dp[j] = hs[j]
        jac[:, j] = (_ellipse_distance(p0 + dp, x, y) - _ellipse_distance(p0 - dp, x, y)) / (
            2 * hs[j]
        )
    res = _ellipse_distance(p0, x, y)
    s2 = float(res @ res) / max(len(x) - 5, 1)
    return s2 * np.linalg.pinv(jac.T @ jac)


@dataclass(frozen=True)
class ClippedFit:
    """Step 9: the model of a clipped outline and its measures, px."""

    model: str
    shape: EllipseFit
    area_px2: float
    perimeter_px: float
    r_eff_sd_px: float
    ar_sd: float


def _r_eff_ellipse(a: float, b: float) -> float:
    area, perim = ellipse_area_perimeter_px(a, b)
    return 2.0 * area / perim


def _block_jackknife(points_xy: np.ndarray, fit_one, n_blocks: int = 8) -> np.ndarray | None:
    """Jackknife covariance of ``fit_one``'s parameter vector over contiguous blocks of
    points (ordered by angle about their mean): correlated deviations such as roughness
    count at their real weight, which the white-noise linearised covariance misses."""
    c = points_xy.mean(axis=0)
    order = np.argsort(np.arctan2(points_xy[:, 1] - c[1], points_xy[:, 0] - c[0]))
    blocks = np.array_split(order, n_blocks)
    est = []
    for k in range(n_blocks):
        keep = np.concatenate([blocks[j] for j in range(n_blocks) if j != k])
        value = fit_one(points_xy[keep])
        if value is None:
            return None
        est.append(value)
    est = np.array(est)
    dev = est - est.mean(axis=0)
    return (n_blocks - 1) / n_blocks * dev.T @ dev


def _ellipse_ar_reff(points_xy: np.ndarray) -> np.ndarray | None:
    fit = fit_ellipse_direct(points_xy)
    if fit is None:
        return None
    return np.array([fit.a_px / fit.b_px, _r_eff_ellipse(fit.a_px, fit.b_px)])


def visible_fraction(shape: EllipseFit, frame_shape: tuple[int, int]) -> float:
    """Fraction of the perimeter of ``shape`` (ellipse or circle) inside the frame."""
    x, y, ds = shape.perimeter_samples(720)
    inside = (x >= 0) & (x <= frame_shape[1] - 1) & (y >= 0) & (y <= frame_shape[0] - 1)
    return float(ds[inside].sum() / ds.sum())


_SHARE_SAMPLES = 1440  # perimeter samples of bridged_share


def bridged_share(
    fit: EllipseFit, points_xy: np.ndarray, *, exceeding: float | None = None
) -> float:
    """Share of the ellipse's perimeter (by arc length) in the angular gaps between the
    measured edge points (polar angles about the ellipse centre; a gap is wider than 3 x
    the median angle between neighbours): the part of the outline the model supplies.

    Rays cast at equal angles see a stretch hidden under the needle as a few rays, but an
    ellipse fitted to a short visible arc may run far along the needle: by arc length that
    stretch can be most of the perimeter.

    ``exceeding``: only whether the share exceeds this matters to the caller; 0 is
    returned without the perimeter sums when the gaps' angles bound it to at most that
    (:func:`_share_bound`), else the share as without it.
    """
    if len(points_xy) < 3:
        return 1.0
    phi = np.sort(np.arctan2(points_xy[:, 1] - fit.cy_px, points_xy[:, 0] - fit.cx_px))
    step = np.empty_like(phi)  # np.diff(phi, append=phi[0] + 2 pi)
    np.subtract(phi[1:], phi[:-1], out=step[:-1])
    step[-1] = (phi[0] + 2 * math.pi) - phi[-1]
    wide = step > 3.0 * _median(step)
    if not wide.any():  # no gap: 0 of a positive perimeter (a fitted ellipse has a, b > 0)
        return 0.0
    if exceeding is not None and _share_bound(fit, step[wide]) <= exceeding:
        return 0.0
    x, y, ds = fit.perimeter_samples(_SHARE_SAMPLES)
    ang = np.arctan2(y - fit.cy_px, x - fit.cx_px)
    k = np.searchsorted(phi, ang, side="right") - 1  # the point before, cyclically
    in_gap = wide[k % len(phi)]
    return float(ds[in_gap].sum() / ds.sum())


def _share_bound(fit: EllipseFit, gaps_rad: np.ndarray) -> float:
    """An upper bound of :func:`bridged_share` from the widths (rad) of its gaps alone.

    Its ``n`` perimeter samples lie at parameter steps ``h = 2 pi / n``; each stands for
    ``ds <= a h`` (central differences: ``sin h`` x the speed, ``<= a``; the ends' one-sided
    chord ``2 sin(h / 2) a``) and ``ds >= b sin h``, so the sum is at least ``n b sin h``.
    Their polar angles about the centre advance by at least ``h b / a`` a sample (``d phi /
    dt = a b / (a^2 cos^2 t + b^2 sin^2 t)``), so a gap of width ``w`` holds at most
    ``w a / (h b) + 1`` of them (one more for the rounding of the angles). Hence share <=
    ``sum_gaps (w a / (h b) + 2) a h / (n b sin h)``, inflated by 1e-9 for rounding."""
    if not fit.b_px > 0:
        return math.inf
    n = _SHARE_SAMPLES
    h = 2 * math.pi / n
    ar = fit.a_px / fit.b_px
    count = float(gaps_rad.sum()) * ar / h + 2.0 * len(gaps_rad)
    return count * ar * h / (n * math.sin(h)) * (1.0 + 1e-9)


def fit_clipped(
    fit: EllipseFit, points_xy: np.ndarray, *, ellipse_ok: bool, options: SegmentOptions
) -> ClippedFit | None:
    """Step 9: an ellipse where the visible arcs constrain it, a circle where they do not.

    The ellipse is kept when it describes the points (``ellipse_ok``), the standard
    deviation of its AR is at most ``max_clipped_ar_sd`` (the larger of the linearised
    estimate and a block jackknife over the arcs), and the Bayesian information criterion
    of its geometric residuals (``n ln(RSS / n) + k ln n``, k = 5 against 3) is lower
    than the circle's: its two extra parameters must earn their place on the visible arcs.
    """
    n = len(points_xy)
    circle = fit_circle(points_xy)
    x, y = points_xy[:, 0], points_xy[:, 1]
    p_e = np.array([fit.cx_px, fit.cy_px, fit.a_px, fit.b_px, math.radians(fit.angle_deg)])
    rss_e = max(float(np.sum(_ellipse_distance(p_e, x, y) ** 2)), 1e-12)
    prefer = circle is None
    if circle is not None:
        rss_c = max(circle[2] ** 2 * n, 1e-12)
        prefer = n * math.log(rss_e / n) + 5 * math.log(n) < n * math.log(rss_c / n) + 3 * math.log(
            n
        )
    if ellipse_ok and prefer:
        cov = ellipse_covariance(fit, points_xy)
        a, b = fit.a_px, fit.b_px
        h = 1e-4 * a
        g_ar = np.array([0, 0, 1 / b, -a / b**2, 0])
        g = np.zeros(5)
        g[2] = (_r_eff_ellipse(a + h, b) - _r_eff_ellipse(a - h, b)) / (2 * h)
        g[3] = (_r_eff_ellipse(a, b + h) - _r_eff_ellipse(a, b - h)) / (2 * h)
        jk = _block_jackknife(points_xy, _ellipse_ar_reff)
        ar_var = max(float(g_ar @ cov @ g_ar), jk[0, 0] if jk is not None else math.inf)
        sd = math.sqrt(max(float(g @ cov @ g), jk[1, 1] if jk is not None else 0.0))
        if math.sqrt(ar_var) <= options.max_clipped_ar_sd:
            area, perim = ellipse_area_perimeter_px(a, b)
            return ClippedFit("ellipse", fit, area, perim, sd, math.sqrt(ar_var))
    if circle is None:
        return None
    (cx, cy, r), ccov, rms = circle
    conic = (1.0, 0.0, 1.0, -2 * cx, -2 * cy, cx**2 + cy**2 - r**2)
    shape = EllipseFit(cx, cy, r, r, 0.0, rms, n, conic)
    jk = _block_jackknife(points_xy, lambda p: (c := fit_circle(p)) and c[0])
    r_var = max(float(ccov[2, 2]), jk[2, 2] if jk is not None else 0.0)
    return ClippedFit("circle", shape, math.pi * r * r, 2 * math.pi * r, math.sqrt(r_var), math.nan)


def _clipped_measures(fit, points_xy, ellipse_ok, frame_shape, opts, reasons):
    """Step 9 for :func:`measure_frame`: (shape, A, P, R_eff sd, measures, visible) of a
    clipped outline, appending to ``reasons`` what makes it unsure; None without a model."""
    cf = fit_clipped(fit, points_xy, ellipse_ok=ellipse_ok, options=opts)
    if cf is None:
        reasons.append("no arc model")
        return None
    visible = visible_fraction(cf.shape, frame_shape)
    if visible < opts.min_visible_fraction:
        reasons.append(f"only {visible:.0%} of the outline inside the frame")
    r_eff = 2.0 * cf.area_px2 / cf.perimeter_px
    if not cf.r_eff_sd_px <= opts.max_clipped_r_eff_sd_fraction * r_eff:
        reasons.append(f"arc model uncertain (R_eff sd {cf.r_eff_sd_px / r_eff:.1%})")
    return cf.shape, cf.area_px2, cf.perimeter_px, cf.r_eff_sd_px, cf.model, visible


def measure_frame(
    frame: np.ndarray,
    background: BackgroundModel,
    *,
    centre_xy_px: tuple[float, float],
    radius_px: float,
    prior: EllipseFit | PolarOutline | None = None,
    band_px: float | None = None,
    band_shift_px: float = 0.0,
    level: float | None = None,
    n_level_passes: int = 2,
    options: SegmentOptions | None = None,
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
    prior : EllipseFit or PolarOutline, optional
        Expected outline: the search band follows it, ray by ray.
    band_px : float, optional
        Half-width of the search band around the expected radius, px; None searches
        each ray from the centre out to ``2 radius_px + 10`` px (the robust path).
    band_shift_px : float
        Expected growth since ``prior``, px: the band is centred on prior + shift.
    level : float, optional
        First-pass half level (ratio units), e.g. the previous frame's; default halfway
        between 1 and the 5th percentile of the ratio samples.
    n_level_passes : int
        Re-measurements of the half level (each followed by a new crossing search);
        1 suffices when ``level`` comes from the previous frame.
    options : SegmentOptions, optional
        Thresholds (module docstring, steps 2-10); defaults when None.
    path : str
        Label stored in the result (``cheap`` or ``robust``).

    Returns
    -------
    FrameMeasure
    """
    # Long only by its signature and docstring (48 lines); the body is 68 lines of named
    # steps, each a helper above.
    opts = options if options is not None else SegmentOptions()
    frame = _checked_frame(frame, background, radius_px)
    needle = background.needle_mask
    rays = sample_rays(frame, background, centre_xy_px=centre_xy_px, radius_px=radius_px,
                       prior=prior, band_px=band_px, band_shift_px=band_shift_px,
                       options=opts)  # fmt: skip
    if rays is None:
        return _no_measure("rays leave the frame", "unsure", 0, path)
    edge, why = find_edge(rays, needle, level=level, n_level_passes=n_level_passes,
                          min_rim_contrast=opts.min_rim_contrast,
                          rim_noise_k=opts.rim_noise_k, transfer=_transfer_of(opts),
                          frame=frame, background=background,
                          fading_rim=opts.fading_rim)  # fmt: skip
    if edge is None:
        return _no_measure(why, "no_bubble", rays.n_rays, path)
    rc = classify_rays(rays, edge, needle)
    if rc.usable.sum() < 6:
        return _no_measure("too few edge points", "unsure", rays.n_rays, path)
    points = np.column_stack([rc.ex, rc.ey])
    fit, inl = fit_ellipse_robust(points[rc.usable])
    if fit is None:
        return _no_measure("ellipse fit failed", "unsure", rays.n_rays, path)
    n_rays = rays.n_rays
    used = np.zeros(n_rays, dtype=bool)
    used[np.nonzero(rc.usable)[0][inl]] = True
    rc = needle_hidden(rays, edge, rc, fit, used, needle)
    width_px, noise_px = edge_width_noise(rays, edge, used)
    axes = _blur_corrected(fit, points[used], rays, edge, width_px, opts)
    clipped = bool(rc.clipped.any())
    visible = 1.0 - _fraction(rc.clipped)
    # Step 6b: a rim no wider than the blur (a small bubble) puts the half level off.
    profile = None
    if (opts.fit_edge_profile and not edge.rim_resolved
            and rim_unresolved(rays, edge, used, width_px, opts.rim_flat_fraction)):  # fmt: skip
        profile = fit_edge_profile(frame, background, rays, edge, used, width_px)
    rc_outline = rc if profile is None else profile_corrected(rays, edge, rc, fit, profile)
    if profile is None and edge.rim_resolved:  # the half level of a blurred curved edge
        # lies s^2 kappa / 2 inside it (step 4 read the levels past the blur); kappa the
        # mean curvature 1 / sqrt(a b): an elongated outline's tips are step 8b's
        cos = edge.normal_cos if edge.normal_cos is not None else np.ones(rays.n_rays)
        shift = 0.5 * edge.rim_resolved**2 / math.sqrt(fit.a_px * fit.b_px)
        shift = shift / np.maximum(cos, _OBLIQUE_COS)
        rc_outline = RayClasses(rc.ex + rays.ux * shift, rc.ey + rays.uy * shift, rc.clipped,
                                rc.on_needle, rc.usable)  # fmt: skip
    sigma = profile.sigma_px if profile is not None else width_px / 1.349
    area, perim, jitter, outline, on_outline, extra = _outline_and_gaps(
        frame, background, rays, edge, rc_outline, fit, noise_px, opts, sigma
    )
    # A tip that only the rays of step 5b reach may run past the frame border.
    clipped = clipped or bool(extra is not None and extra.clipped.any())
    # Clipped and needle rays are expected gaps; judge the coverage on the others.
    expected = ~(rc.clipped | rc.on_needle)
    coverage = _fraction(on_outline[expected]) if expected.any() else 0.0
    radius = math.sqrt(fit.a_px * fit.b_px)
    semi_minor = fit.b_px
    if profile is not None:  # the size of the outline the profile placed (step 6b)
        semi_minor += profile.offset_px + 0.5 * profile.sigma_px**2 * fit.b_px / fit.a_px**2
    reasons, lost = judge_outline(
        coverage=coverage, n_used=int(on_outline.sum()), edge_width_px=width_px,
        semi_minor_px=semi_minor, jitter_px=jitter, edge_noise_px=noise_px, radius_px=radius,
        implausible=not fit.a_px < 4 * max(frame.shape), options=opts, profile=profile,
    )  # fmt: skip
    if band_px is not None:
        beyond = int(np.count_nonzero(beyond_band(rays, edge, needle)))
        if beyond:
            reasons.append(f"outline beyond the search band on {beyond} rays")
    ellipse_ok = judge_ellipse(fit, edge_noise_px=noise_px, radius_px=radius, options=opts)
    shape, sd, measures = fit, math.nan, "outline+ellipse" if ellipse_ok else "outline"
    too_bridged = 0.0
    if clipped:
        outline = None
        arc = _clipped_measures(fit, points[used], ellipse_ok, frame.shape, opts, reasons)
        if arc is not None:
            shape, area, perim, sd, measures, visible = arc
            if visible >= 1.0:
                # The arc model lies inside the frame where the rays saw the lens reach
                # its border (the tips of a thin lens, some only by step 5b): the part
                # of the rays that did.
                n_ex, ex_clipped = (
                    (0, 0) if extra is None else (len(extra.theta), extra.clipped.sum())
                )
                visible = 1.0 - (rc.clipped.sum() + ex_clipped) / (n_rays + n_ex)
    else:
        sd, too_bridged = _unclipped_r_eff_sd(
            fit, points, on_outline, rc, jitter, noise_px, area, perim, opts, reasons
        )
        if profile is not None:  # R_eff moves with the edge offset (step 6b)
            sd = math.hypot(sd, profile.offset_sd_px)
        if not too_bridged:
            _r_eff_sd_gate(sd, 2.0 * area / perim if perim > 0 else math.nan, opts, reasons)
    points_out, used_out = _kept_points(points, used, edge, rc, extra)
    common = dict(
        clipped=clipped, ellipse=axes, points_xy=points_out, used=used_out, n_rays=n_rays,
        valid_fraction=_fraction(rc.usable), needle_fraction=_fraction(rc.on_needle),
        level=edge.level, rim_contrast=edge.rim_contrast, rim_noise=edge.rim_noise, path=path,
        edge_width_px=width_px,
        ellipse_ok=ellipse_ok, visible_fraction=visible, edge_noise_px=noise_px,
        jitter_px=jitter, shape_fit=shape, outline_lost=lost, bridged_share=too_bridged,
    )  # fmt: skip
    if reasons:
        blurred = small = None
        if all(r.startswith("edge width ") for r in reasons) or (  # step 12b may take it back
            all(r.startswith("too small ") for r in reasons)  # step 12c may: the blur's
            and (sigma / semi_minor) ** 2 <= opts.max_clipped_r_eff_sd_fraction  # bias bound
        ):
            held = FrameMeasure(
                ok=True, reason="", quality="clipped" if clipped else "ok", area_px2=area,
                perimeter_px=perim, r_eff_px=2.0 * area / perim, measures=measures,
                r_eff_sd_px=sd, outline=outline, **common
            )  # fmt: skip
            blurred, small = (held, None) if reasons[0].startswith("edge width ") else (None, held)
        return FrameMeasure(
            ok=False, reason="; ".join(reasons), quality="unsure", area_px2=math.nan,
            perimeter_px=math.nan, r_eff_px=math.nan, measures="none", blurred=blurred,
            small=small, **common
        )  # fmt: skip
    return FrameMeasure(
        ok=True, reason="", quality="clipped" if clipped else "ok", area_px2=area,
        perimeter_px=perim, r_eff_px=2.0 * area / perim, measures=measures, r_eff_sd_px=sd,
        outline=outline, **common
    )  # fmt: skip


def _blur_corrected(fit, points_used, rays, edge, width_px, opts) -> EllipseFit:
    """Step 7b: the ellipse whose axes, AR and angle are reported (:func:`correct_edge_blur`
    with the edge width and the rim depths of this frame), or ``fit`` when switched off."""
    if not opts.correct_edge_blur or not math.isfinite(width_px):
        return fit
    sigma = width_px / (2 * 0.6745)  # 25-75 % width of a Gaussian-blurred step
    if edge.rim_depth_px is not None:
        depth = edge.rim_depth_px[edge.found]
    else:
        depth = _rim_depth_px(np.hypot(points_used[:, 0] - rays.cx, points_used[:, 1] - rays.cy))
    bias = rim_sample_bias(sigma, depth, rays.step)
    return correct_edge_blur(fit, points_used, sigma_px=sigma, level_bias=bias)


def _checked_frame(frame: np.ndarray, background: BackgroundModel, radius_px: float) -> np.ndarray:
    """:func:`measure_frame`'s input checks; the frame with unit column stride."""
    frame = np.ascontiguousarray(frame)  # cv2.remap needs unit column stride
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D gray, got shape {frame.shape}")
    if frame.shape != background.image.shape:
        raise ValueError(f"frame shape {frame.shape} != background {background.image.shape}")
    if not (np.isfinite(radius_px) and radius_px > 0):
        raise ValueError(f"radius_px must be positive, got {radius_px}")
    return frame


def _outline_and_gaps(frame, background, rays, edge, rc, fit, noise_px, opts, sigma_px=math.nan):
    """Step 5 of :func:`measure_frame`: the outline series, refined in its gaps (step 5b).

    Returns area, perimeter, jitter, outline, on_outline (per ray) and the extra tip
    rays (None when none were searched).
    """
    n_rays = rays.n_rays
    area, perim, jitter, outline, on_outline, irregular = outline_area_perimeter(
        fit, rays.theta, rc.ex, rc.ey, rc.usable, opts.n_harmonics, noise_px=noise_px
    )
    # Only an outline with points off its series can hide a tip between rays (step 5b).
    extra = refine_gaps(frame, background, rays, edge, rc) if irregular else None
    if extra is not None:
        area, perim, jitter, outline, on_all, _ = outline_area_perimeter(
            fit, np.concatenate([rays.theta, extra.theta]), np.concatenate([rc.ex, extra.ex]),
            np.concatenate([rc.ey, extra.ey]), np.concatenate([rc.usable, extra.usable]),
            opts.n_harmonics, n_grid=n_rays, noise_px=noise_px,
        )  # fmt: skip
        on_outline = on_all[:n_rays]
    if opts.deblur_tips and outline is not None and outline.feature and math.isfinite(sigma_px):
        # A tip the blur rounds (step 8b): A and P of the deblurred outline, the
        # perimeter keeping its noise correction.
        sharp = deblurred_outline(outline, sigma_px, tip_curvature=opts.tip_curvature_blur)
        if sharp is not outline:
            a0, p0 = _polar_area_perimeter(outline)
            a1, p1 = _polar_area_perimeter(sharp)
            area, perim, outline = area + (a1 - a0), perim + (p1 - p0), sharp
    return area, perim, jitter, outline, on_outline, extra


def _polar_area_perimeter(outline: PolarOutline) -> tuple[float, float]:
    """Area and perimeter (px) of the polygon through an outline's points."""
    ang = outline.angles()
    x, y = outline.r_px * np.cos(ang), outline.r_px * np.sin(ang)
    return _polygon_area(x, y), _polygon_perimeter(x, y)


def _unclipped_r_eff_sd(fit, points, on_outline, rc, jitter, noise_px, area, perim, opts, reasons):
    """The R_eff sd of an unclipped outline and the share bridged by the ellipse.

    Returns (sd, too_bridged): too_bridged is the bridged share when it makes the sd too
    large (a reason is then appended to ``reasons``), else 0.
    """
    too_bridged = 0.0
    sd = max(jitter, noise_px if math.isfinite(noise_px) else 0.0) / math.sqrt(on_outline.sum())
    # The stretch bridged by the ellipse (needle, an occluder, rejected rays) may leave
    # it as far as the rest of the outline does: its share of the uncertainty.
    bridged = _fraction(~on_outline & ~rc.clipped)
    sd = math.hypot(sd, fit.residual_px * bridged)
    # By arc length the bridged stretch can be far larger than its share of the rays
    # (a short visible arc, an ellipse running along the needle): the arc beyond the
    # rays' share is the model's alone, uncertain by how far the ellipse moves when
    # arcs of the data are left out (block jackknife of its R_eff).
    pts = points[on_outline]
    share = bridged_share(fit, pts, exceeding=2.0 * bridged) if bridged > 0 else 0.0
    # The usual needle gap has share ~ bridged (their difference is the resolution
    # of the two measures; for a lobed outline the ellipse's jackknife is its misfit,
    # large): only an arc at least twice what the rays say is the model's alone.
    if share > 2.0 * bridged:
        jk = _block_jackknife(pts, _ellipse_ar_reff)
        jk_sd = math.sqrt(jk[1, 1]) if jk is not None else math.inf
        sd = math.hypot(sd, jk_sd * (share - bridged))
        r_eff = 2.0 * area / perim
        if not sd <= opts.max_clipped_r_eff_sd_fraction * r_eff:
            too_bridged = share
            reasons.append(
                f"{share:.0%} of the outline bridged by the ellipse (R_eff sd {sd / r_eff:.1%})"
            )
    return sd, too_bridged


def _r_eff_sd_gate(sd_px: float, r_eff_px: float, opts: SegmentOptions, reasons: list) -> None:
    """Step 10: an unclipped outline whose own R_eff sd (1 sigma) exceeds
    ``max_unclipped_r_eff_sd_fraction`` of R_eff cannot claim its R_eff (e.g. an interlaced
    onset frame, one field without the bubble yet): a reason naming the sd and the bound
    is appended to ``reasons``. A sd that is not a number gates nothing."""
    limit = opts.max_unclipped_r_eff_sd_fraction
    if r_eff_px > 0 and sd_px > limit * r_eff_px:
        reasons.append(f"R_eff sd {sd_px / r_eff_px:.2%} of R_eff > {limit:.2%}")


def _kept_points(points, used, edge, rc, extra):
    """The edge points kept with the measure (off the frame border and the needle) and
    which of them the ellipse used; the tip rays of step 5b belong to the outline too."""
    keep = edge.found & ~rc.clipped & ~rc.on_needle
    points_out, used_out = points[keep], used[keep]
    if extra is not None and extra.usable.any():
        points_out = np.vstack([points_out, np.column_stack([extra.ex, extra.ey])[extra.usable]])
        used_out = np.concatenate([used_out, np.zeros(int(extra.usable.sum()), dtype=bool)])
    return points_out, used_out


# --------------------------------------------------------------------- step 12d: image fit
@dataclass(frozen=True)
class BlobFit:
    """A small bubble measured by an image-model fit (step 12d, :func:`fit_small_bubble`).

    Attributes
    ----------
    ellipse : EllipseFit
        The fitted outer ellipse (full-frame px; ``residual_px`` the fit's RMS residual
        over the measured noise, ``n_points`` the pixels fitted, ``conic`` zeros).
    area_px2, perimeter_px, r_eff_px : float
        ``pi a b``, the ellipse's exact perimeter and ``2A/P``.
    r_eff_sd_px, ar_sd : float
        Standard deviations from the fit's Jacobian, scaled by the larger of the noise
        measured in the patch's bubble-free ring and the residual's RMS about the bubble,
        times the noise's correlation (its autocorrelation summed over +-2 px).
    sigma_px : float
        Blur sd (Gaussian PSF) of the fit: the movie's, or fitted about it.
    rim_contrast : float
        Background level minus rim level (ratio units).
    noise : float
        Per-pixel noise of the ratio in the ring (ratio units).
    residual_ratio : float
        RMS residual within the bubble's reach over ``noise``.
    inflation : float
        The correlated noise's variance factor (>= 1).
    """

    ellipse: EllipseFit
    area_px2: float
    perimeter_px: float
    r_eff_px: float
    r_eff_sd_px: float
    ar_sd: float
    sigma_px: float
    rim_contrast: float
    noise: float
    residual_ratio: float
    inflation: float


def _blob_super(a_px: float) -> int:
    """Sub-pixels per pixel (each way) of the rendered model: 4 for a small bubble (semi-
    major axis under 12 px), 2 above (its edge's curvature over a sub-pixel is less; the
    check of step 12d on the first good frame, 4 x fewer renderings' pixels)."""
    return 4 if a_px < 12.0 else 2


def _blob_shape(p: np.ndarray) -> tuple[float, float, float, float, float]:
    """Centre (x, y), semi-axes a >= b and angle (rad) of the parameters ``(cx, cy,
    ln sqrt(a b), eta cos 2 theta, eta sin 2 theta, ...)`` with ``a / b = exp(2 eta)``
    (smooth through the circle, where the angle is undefined)."""
    r, eta = math.exp(p[2]), math.hypot(p[3], p[4])
    return (
        float(p[0]),
        float(p[1]),
        r * math.exp(eta),
        r * math.exp(-eta),
        0.5 * math.atan2(p[4], p[3]),
    )


def _blob_coverage(xs, ys, p: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel coverage of the outer ellipse and of the inner one (scale ``q``), each
    anti-aliased over one sub-pixel by the first-order distance to its edge."""
    cx, cy, a, b, th = _blob_shape(p)
    c, s = math.cos(th), math.sin(th)
    dx, dy = xs - cx, ys - cy
    xr, yr = c * dx + s * dy, -s * dx + c * dy
    u = np.sqrt((xr / a) ** 2 + (yr / b) ** 2)
    g = np.sqrt((xr / a**2) ** 2 + (yr / b**2) ** 2) / np.maximum(u, 1e-9)
    g = np.maximum(g, 1e-9)
    q = p[5]
    return (np.clip(0.5 - (u - 1.0) / g * scale, 0.0, 1.0),
            np.clip(0.5 - (u - q) / g * scale, 0.0, 1.0))  # fmt: skip


def _blob_render(xs, ys, p, shape_px, needle=None) -> tuple[np.ndarray, ...]:
    """The outer and inner ellipses' coverage, times the needle's transmission at the
    sub-pixel grid (``needle``, None: no needle), blurred by the PSF (sd ``p[6]``; the
    inner edge by ``p[7]``: a lens whose interior rises gradually) and integrated over
    each pixel, each over the needle's image blurred by the PSF (the frame over the
    background: light passes bubble and needle): (pixels,) arrays."""
    h, w = shape_px
    k = xs.shape[1] // w

    def blurred(img, sd):
        img = cv2.GaussianBlur(img.reshape(h * k, w * k), (0, 0), max(sd, 0.05) * k,
                               borderType=cv2.BORDER_REPLICATE)  # fmt: skip
        return img.reshape(h, k, w, k).mean(axis=(1, 3)).ravel()

    outer, inner = _blob_coverage(xs, ys, p, k)
    if needle is None:
        return blurred(outer, p[6]), blurred(inner, p[7])
    shade = np.maximum(blurred(needle, p[6]), 1e-3)
    return blurred(outer * needle, p[6]) / shade, blurred(inner * needle, p[7]) / shade


def _noise_inflation(resid: np.ndarray, keep: np.ndarray, reach: int = 2) -> float:
    """Variance factor of a smooth estimate under spatially correlated noise: the
    residual's autocorrelation summed over lags up to ``reach`` px (1 for white noise),
    from the kept pixels only."""
    r = np.where(keep, resid, 0.0)
    m = keep.astype(np.float64)
    var = float((r * r).sum() / max(m.sum(), 1.0))
    if var <= 0:
        return 1.0
    h, w = r.shape
    total = 0.0
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            a = r[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)]
            b = r[max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)]
            ma = m[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)]
            mb = m[max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)]
            n = float((ma * mb).sum())
            if n > 0:
                total += float((a * b).sum()) / n / var
    return max(total, 1.0)


def fit_small_bubble(
    ratio: np.ndarray,
    light: np.ndarray,
    needle: np.ndarray | None,
    origin_xy_px: tuple[float, float],
    start: EllipseFit,
    sigma_px: float,
) -> BlobFit | None:
    """Step 12d: a small bubble's outline by fitting an image model to the pixels.

    The model (ratio units, per pixel): ``B + gx x + gy y + (D - B) O + (C - D) I``, with
    O the outer ellipse (centre, semi-axes, angle) and I the inner one (the same ellipse
    scaled by ``q``: the lens's bright interior), each rendered by sub-pixel coverage
    (:func:`_blob_super` each way per pixel, anti-aliased over one sub-pixel),
    multiplied by the needle's transmission (light passes both: the needle hides the
    bubble), blurred by a Gaussian PSF of sd s, integrated over the pixel and divided by
    the needle's image so blurred (as the frame is by the background). The levels B, gx,
    gy, D, C enter linearly and are solved inside each evaluation (variable projection);
    the centre, axes, angle, q and s by least squares (scipy), s starting from
    ``sigma_px``. The standard deviations come from the Jacobian at the solution (the
    projected one: the levels' uncertainty is in it), scaled by the larger of the noise
    in the patch's ring beyond the bubble's reach and the residual's RMS within it (a
    model that does not describe the blob inflates its own sd), times the noise's
    correlation (:func:`_noise_inflation`: a codec's or a blur's correlated noise).

    Parameters
    ----------
    ratio : (h, w) float array
        The frame over the background in light (1 = gel), a patch around the bubble.
    light : (h, w) float array
        The background over the gel's level: each pixel's weight (the ratio's noise goes
        as its inverse); 0 leaves a pixel out (unlit).
    needle : (h k, w k) float array or None
        The needle's transmission at the model's sub-pixel grid (k = :func:`_blob_super` of the start),
        1 off it; None without a needle in the patch.
    origin_xy_px : (float, float)
        Full-frame coordinates of the patch's pixel (0, 0).
    start : EllipseFit
        Start (full-frame px): the frame's outline ellipse.
    sigma_px : float
        Start of the PSF's sd (px): the edge width / 1.349 of a good frame.

    Returns
    -------
    BlobFit or None
        None when too few pixels are kept, the fit fails, no dark rim is fitted, the ring
        or the bubble's reach holds too few kept pixels, or the covariance is singular.
    """
    from scipy.optimize import least_squares

    h, w = ratio.shape
    keep = light > 0
    if keep.sum() < 30 or h < 8 or w < 8:
        return None
    k = _blob_super(start.a_px)
    sub = (np.arange(w * k) + 0.5) / k - 0.5
    xs, ys = np.meshgrid(sub, (np.arange(h * k) + 0.5) / k - 0.5)
    px, py = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    sel = keep.ravel()
    wt = light.ravel().astype(np.float64)[sel]
    data = ratio.ravel().astype(np.float64)[sel]
    basis0 = np.column_stack([np.ones(sel.sum()), (px.ravel()[sel] - w / 2) / w,
                              (py.ravel()[sel] - h / 2) / h])  # fmt: skip

    def levels(p):
        o, i = _blob_render(xs, ys, p, (h, w), needle)
        basis = np.column_stack([basis0, o[sel], i[sel]])
        coef = np.linalg.lstsq(basis * wt[:, None], data * wt, rcond=None)[0]
        return coef, basis

    def residual(p):
        coef, basis = levels(p)
        return (basis @ coef - data) * wt

    ox, oy = origin_xy_px
    eta = 0.5 * math.log(max(start.a_px, 1.0) / max(start.b_px, 0.5))
    th = 2 * math.radians(start.angle_deg)
    r0 = math.sqrt(max(start.a_px * start.b_px, 1.0))
    p0 = np.array([start.cx_px - ox, start.cy_px - oy, math.log(r0), eta * math.cos(th),
                   eta * math.sin(th), 0.5, sigma_px, sigma_px])  # fmt: skip
    lo = [p0[0] - 0.5 * r0 - 2, p0[1] - 0.5 * r0 - 2, math.log(0.8), -1.5, -1.5, 0.02,
          0.3 * sigma_px, 0.3 * sigma_px]  # fmt: skip
    hi = [p0[0] + 0.5 * r0 + 2, p0[1] + 0.5 * r0 + 2, math.log(3 * r0 + 2), 1.5, 1.5, 0.95,
          3.0 * sigma_px + 0.5, 4.0 * sigma_px + 1.0]  # fmt: skip
    try:
        res = least_squares(residual, p0, bounds=(lo, hi), x_scale="jac", diff_step=1e-4,
                            max_nfev=200)  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return None
    p = res.x
    contrast = -float(levels(p)[0][3])  # B - D
    if not contrast > 0:
        return None
    cx, cy, a, b, th = _blob_shape(p)
    resid = np.zeros(h * w)
    resid[sel] = res.fun
    resid = resid.reshape(h, w)
    dist = np.hypot(px - cx, py - cy)
    reach = a + 3.0 * p[6] + 1.0
    ring, inner = keep & (dist > reach), keep & (dist <= reach)
    if ring.sum() < 20 or inner.sum() < 10:
        return None
    noise = float(np.sqrt(np.mean(resid[ring] ** 2)))
    inner_rms = float(np.sqrt(np.mean(resid[inner] ** 2)))
    if not noise > 0:
        return None
    infl = _noise_inflation(resid, keep)
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * max(noise, inner_rms) ** 2 * infl
    except np.linalg.LinAlgError:
        return None

    def measures(q):
        _, _, qa, qb, _ = _blob_shape(q)
        area, perim = ellipse_area_perimeter_px(qa, qb)
        return np.array([2 * area / perim, qa / qb])

    grad = np.zeros((2, len(p)))
    for j in range(len(p)):
        dp = np.zeros(len(p))
        dp[j] = 1e-5 * max(abs(p[j]), 1.0)
        grad[:, j] = (measures(p + dp) - measures(p - dp)) / (2 * dp[j])
    var = np.einsum("ij,jk,ik->i", grad, cov, grad)
    if not (np.all(np.isfinite(var)) and np.all(var >= 0)):
        return None
    area, perim = ellipse_area_perimeter_px(a, b)
    ellipse = EllipseFit(cx_px=cx + ox, cy_px=cy + oy, a_px=a, b_px=b,
                         angle_deg=(math.degrees(th) + 90.0) % 180.0 - 90.0,
                         residual_px=math.nan, n_points=int(sel.sum()), conic=(0.0,) * 6)  # fmt: skip
    return BlobFit(ellipse=ellipse, area_px2=area, perimeter_px=perim,
                   r_eff_px=2.0 * area / perim, r_eff_sd_px=float(math.sqrt(var[0])),
                   ar_sd=float(math.sqrt(var[1])), sigma_px=float(p[6]), rim_contrast=contrast,
                   noise=noise, residual_ratio=inner_rms / noise, inflation=infl)  # fmt: skip


def small_bubble_patch(
    frame: np.ndarray,
    background: BackgroundModel,
    start: EllipseFit,
    sigma_px: float,
    options: SegmentOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple[float, float]] | None:
    """The patch :func:`fit_small_bubble` fits: ``(ratio, light, needle, origin)``.

    The square ``a + 3 s + 5`` px about the start ellipse's centre (None when it leaves
    the frame); the frame over the background in light (the options' transfer curve);
    ``light`` the background over the gel's level (the median background off the needle
    mask), 0 where under ``min_light_fraction`` (unlit, the needle's core). The needle's
    transmission at the model's sub-pixel grid is the background's (bilinear) cut at half
    way between the gel and the needle's level (its 1st percentile in the patch): a
    straight blurred edge crosses half its step where the edge is. None where the needle's
    level is within ``rim_noise_k`` x the ratio's per-pixel noise (neighbour differences,
    robust, / sqrt 2) of the gel: no needle in the patch.
    """
    half = int(math.ceil(start.a_px + 3.0 * sigma_px + 5.0))
    x0, y0 = int(round(start.cx_px)) - half, int(round(start.cy_px)) - half
    height, width = frame.shape[:2]
    if x0 < 0 or y0 < 0 or x0 + 2 * half + 1 > width or y0 + 2 * half + 1 > height:
        return None
    window = np.s_[y0 : y0 + 2 * half + 1, x0 : x0 + 2 * half + 1]
    grey = frame[window].astype(np.float64)
    bg = np.maximum(background.image[window].astype(np.float64), 1.0)
    transfer = _transfer_of(options)
    if transfer.is_linear:
        ratio, bg_light = grey / bg, bg
    else:
        bg_light = np.maximum(transfer.light(bg), 1e-6)
        ratio = transfer.light(grey) / bg_light
    off = ~background.needle_mask[window]
    if off.sum() < 30:
        return None
    shade = bg_light / _np_median(bg_light[off])
    d = np.diff(np.where(off, ratio, np.nan), axis=1)
    d = d[np.isfinite(d)]
    if len(d) < 20:
        return None
    noise = MAD_TO_SD * _np_median(np.abs(d - _np_median(d))) / math.sqrt(2.0)
    level = float(np.percentile(shade, 1))
    light = np.where(shade >= 1.0 - options.rim_noise_k * noise, shade, 0.0)
    needle = None
    if 1.0 - level > options.rim_noise_k * noise:
        k = _blob_super(start.a_px)
        n = shade.shape[0]
        fine = cv2.resize(shade, (n * k, n * k), interpolation=cv2.INTER_LINEAR)
        needle = np.where(fine < 0.5 * (1.0 + level), max(level, 0.0), 1.0)
    return ratio, light, needle, (float(x0), float(y0))


@dataclass(frozen=True)
class QCFrame:
    """One frame kept for a QC drawing.

    Attributes
    ----------
    frame_index : int
    image : (H, W) uint8
        The frame as read (a reference, not a copy; cropped to ``roi_px`` if one is set).
    row : dict
        Its row of ``MovieResult.frames``.
    needle_mask : (H, W) bool or None
        Needle pixels left out of the fit.
    points_xy : (N, 2) float or None
        Sub-pixel edge points found on the frame, px (in ``image`` coordinates).
    offset_xy : (int, int)
        Full-frame position of ``image``'s top-left pixel (the ``roi_px`` origin): the
        row's millimetres are full-frame, ``image`` coordinates are these px less.
    """

    frame_index: int
    image: np.ndarray
    row: dict
    needle_mask: np.ndarray | None
    points_xy: np.ndarray | None = None
    offset_xy: tuple[int, int] = (0, 0)


@dataclass(frozen=True)
class MovieResult:
    """Result of :func:`segment_movie`.

    Attributes
    ----------
    frames : pandas.DataFrame
        One row per frame read: contract frame columns (mm, s, deg) + :data:`EXTRA_COLUMNS`
        (``clipped`` 0/1, ``quality``, ``fit_residual_px``, ``method`` (``rays-cheap`` /
        ``rays-robust``), ``measures`` (which measures stand), ``visible_fraction``,
        ``edge_noise_px``, ``r_eff_sd_mm``). Undetected frames keep their row with NaN
        measures.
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
    outlines : list of (int, (N, 2) float32 array)
        Sub-pixel outline points (x, y; full-frame px) of every frame with an outline
        before the collapse (:func:`write_outlines`).
    polarity : dict
        ``bright_bubble`` as set and as used, and with ``auto`` the evidence
        (:class:`_PolarityProbe`).
    clock : dict
        Where ``time_s`` comes from (:meth:`cavrheo.video.CaptureClock.record`):
        ``source`` (``pts`` or ``index``), ``reason``, ``n_slots``, ``n_missing_slots``,
        ``largest_gap_slots``, ``step_s``.
    """

    frames: pd.DataFrame
    onset_frame: int | None
    collapse_frame: int | None
    ok: bool
    reason: str
    n_frames: int
    qc: list = field(default_factory=list)
    background: BackgroundModel | None = None
    outlines: list = field(default_factory=list)
    polarity: dict = field(default_factory=dict)
    clock: dict = field(default_factory=dict)

    @property
    def qc_frames(self) -> list:
        """Alias of ``qc`` (DESIGN.md name)."""
        return self.qc


def _better(a: FrameMeasure, b: FrameMeasure) -> FrameMeasure:
    """The more trustworthy of two measures of the same frame."""
    if a.ok != b.ok:
        return a if a.ok else b
    if a.outline_lost != b.outline_lost:  # an outline that is there, if unreliable
        return b if a.outline_lost else a
    ja = a.jitter_px if math.isfinite(a.jitter_px) else math.inf
    jb = b.jitter_px if math.isfinite(b.jitter_px) else math.inf
    return a if (a.valid_fraction, -ja) >= (b.valid_fraction, -jb) else b


def _repeats_start(m: FrameMeasure, centre: tuple[float, float], radius: float,
                   reached: float) -> bool:  # fmt: skip
    """Step 11: whether a robust start at ``centre`` (the blob's) would measure the outline
    ``m`` (the robust measure from the tracked centre, fallen: a collapse) again: ``m`` is
    an outline (ok) whose ellipse holds ``centre``, and the start reaches no farther
    (``radius`` at most the ``reached`` radius of ``m``'s start). Rays from any point
    inside one outline meet it, out to the same reach, so the blob's rays would find it
    again (the demo's collapse frame: areas 51877 / 51906 px2, the same ellipse to 0.1 px)."""
    if not m.ok or m.ellipse is None or not radius <= reached:
        return False
    a, b, c, d, e, f = m.ellipse.conic
    x, y = centre
    return a * x * x + b * x * y + c * y * y + d * x + e * y + f < 0.0


def _equivalent_radius(shape: EllipseFit | PolarOutline | None) -> float:
    """sqrt(a b) of an ellipse, the mean radius of a polar outline (0 for None), px."""
    if shape is None:
        return 0.0
    if isinstance(shape, PolarOutline):
        return math.sqrt(shape.mean_square_radius())
    return math.sqrt(shape.a_px * shape.b_px)


def _outside(x: np.ndarray, y: np.ndarray, frame_shape: tuple[int, int]) -> np.ndarray:
    return (x < 0) | (x > frame_shape[1] - 1) | (y < 0) | (y > frame_shape[0] - 1)


def _exit_directions(
    shape: EllipseFit, frame_shape: tuple[int, int], n: int = 360
) -> tuple[float, float, np.ndarray] | None:
    """(cx, cy, directions in rad) along which ``shape`` lies outside the frame, or None
    when it lies inside."""
    theta = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    r = shape.polar_radius(theta)
    out = _outside(shape.cx_px + r * np.cos(theta), shape.cy_px + r * np.sin(theta), frame_shape)
    return (shape.cx_px, shape.cy_px, theta[out]) if out.any() else None


@dataclass(frozen=True)
class BorderCrossing:
    """Where an outline crosses the frame border: ``side`` (0 top, 1 bottom, 2 left,
    3 right), ``pos_px`` along it, ``inward`` (+1 or -1: the side along the border inside
    the outline) and ``cos`` (of the angle between the border and the outline's normal
    there, at least 0.2: a radial move of d px moves the crossing d / cos along it)."""

    side: int
    pos_px: float
    inward: int
    cos: float


def _border_lines(shape: tuple[int, int]) -> tuple:
    """(pixel lines next to each border, axis to average, fixed coordinate, along x?)."""
    h, w = shape
    d = max(1, min(3, h // 8, w // 8))
    return (
        (np.s_[:d, :], 0, 0.0, True),
        (np.s_[h - d :, :], 0, h - 1.0, True),
        (np.s_[:, :d], 1, 0.0, False),
        (np.s_[:, w - d :], 1, w - 1.0, False),
    )


def border_crossings(
    shape: EllipseFit | PolarOutline, frame_shape: tuple[int, int]
) -> list[BorderCrossing]:
    """The places where the outline ``shape`` crosses the frame border."""
    out = []
    for side, (_, _, fixed, along_x) in enumerate(_border_lines(frame_shape)):
        pos = np.arange(frame_shape[1] if along_x else frame_shape[0], dtype=np.float64)
        x, y = (pos, np.full_like(pos, fixed)) if along_x else (np.full_like(pos, fixed), pos)
        dx, dy = x - shape.cx_px, y - shape.cy_px
        theta = np.arctan2(dy, dx)
        inside = np.hypot(dx, dy) < shape.polar_radius(theta)
        for i in np.nonzero(inside[:-1] != inside[1:])[0]:
            cos = abs(math.cos(theta[i])) if along_x else abs(math.sin(theta[i]))
            out.append(BorderCrossing(side, i + 0.5, 1 if inside[i + 1] else -1, max(cos, 0.2)))
    return out


def find_border_edges(
    frame: np.ndarray,
    background: BackgroundModel,
    crossings: list[BorderCrossing],
    *,
    band_px: float,
    level: float,
) -> list[BorderCrossing | None]:
    """The rim's edge along the frame border near each of ``crossings`` (the crossing at
    its new place), or None where it is not found.

    Along each border the profile is the mean of the pixel lines next to it (up to 3),
    frame / background over the gain of :func:`sample_rays` (the ratio image's 90th
    percentile). The edge is the crossing of ``level`` (the half level between rim and
    background of the last good frame), dark on the crossing's inward side, nearest its
    old place within ``band_px / cos`` (``band_px`` of radial motion), where 80 % of the
    samples 2 to ``2 + band_px`` px inward are below the level and 80 % of those outward
    above it: a rim, not a crack line narrower than the band, nor background. The needle
    mask is left out.
    """
    if not crossings:
        return []
    gain = max(_ratio_p90(frame, background), 1e-6)
    lines = _border_lines(frame.shape)
    profiles: dict[int, np.ndarray] = {}
    n_in = max(3, int(math.ceil(band_px)))
    out: list[BorderCrossing | None] = []
    for c in crossings:
        if c.side not in profiles:
            sl, axis, _, _ = lines[c.side]
            ratio = (frame[sl] / np.maximum(background.image[sl], 1.0)).mean(axis=axis) / gain
            profiles[c.side] = np.where(background.needle_mask[sl].any(axis=axis), np.nan, ratio)
        ratio = profiles[c.side]
        n = len(ratio)
        below = ratio < level  # nan: False
        edges = np.nonzero(below[:-1] != below[1:])[0]  # between e and e + 1
        near = np.abs(edges + 0.5 - c.pos_px) <= band_px / c.cos
        cand = edges[near & (below[np.minimum(edges + 1, n - 1)] == (c.inward > 0))]
        found = None
        for e in cand[np.argsort(np.abs(cand + 0.5 - c.pos_px))]:
            first_in, first_out = (e + 3, e - 2) if c.inward > 0 else (e - 2, e + 3)
            a = ratio[np.clip(first_in + c.inward * np.arange(n_in), 0, n - 1)]
            b = ratio[np.clip(first_out - c.inward * np.arange(n_in), 0, n - 1)]
            a, b = a[np.isfinite(a)], b[np.isfinite(b)]
            if (
                len(a) >= 3
                and len(b) >= 3
                and np.mean(a < level) >= 0.8
                and np.mean(b > level) >= 0.8
            ):
                found = replace(c, pos_px=e + 0.5)
                break
        out.append(found)
    return out


FRONT_PROFILE_SAMPLES = 37  # step 14: samples along each ray, from -reach to 2 reach
FRONT_MAX_RAYS = 256  # ... on at most this many of the outline's points (evenly spread)


def front_light_profile(frame: np.ndarray, model: BackgroundModel, m: FrameMeasure,
                        options: SegmentOptions) -> dict | None:  # fmt: skip
    """Step 14: is the edge found a bright rim's inner edge (front light)?

    A front-lit bubble is a grey interior in a bright specular rim on a darker gel; seen
    as a dark bubble (``bright_bubble: false``) its edge is found where the interior meets
    the rim, inside the outline by the rim's width. Along the outward normal of each
    outline point (from the ellipse centre; at most :data:`FRONT_MAX_RAYS` points) the
    frame's ratio to the background is sampled from ``-reach`` to ``2 reach``, ``reach =
    max(front_rim_reach x R, 3 x the frame's edge width)``; off-frame and needle samples
    are left out. Over the rays (medians), in the same frame:

    - the gel's level: the profile beyond ``1.25 reach``;
    - the **excess**: the profile's highest point within ``reach`` outside the edge over
      the gel's level, minus 1;
    - the interior's **departure**: 1 minus the profile inside the edge over the gel's;
    - the **threshold**: ``max(onset_contrast, onset_noise_k x`` the gel's per-sample
      noise there (the spread over the rays, IQR / 1.349, relative to its level)).

    ``front`` when the excess exceeds the threshold (a ring that stands out of the noise
    as an onset does) **and** the interior's departure: the brightest feature by the
    outline is a ring outside it, brighter than the bubble is dark. A back-lit bubble's
    edge meets the gel (excess ~0); a sharpening halo's overshoot is a fraction of the
    step it sits on (the departure). None when the outline has too few points (8) or the
    windows too few samples."""
    e, pts = m.ellipse, m.points_xy
    if e is None or len(pts) < 8 or not m.area_px2 > 0:
        return None
    radius = math.sqrt(m.area_px2 / math.pi)
    width = m.edge_width_px if math.isfinite(m.edge_width_px) else 1.0
    reach = max(options.front_rim_reach * radius, 3.0 * width)
    if len(pts) > FRONT_MAX_RAYS:
        pts = pts[:: int(math.ceil(len(pts) / FRONT_MAX_RAYS))]
    d = pts - np.array([e.cx_px, e.cy_px])
    r = np.hypot(d[:, 0], d[:, 1])
    keep = r > 0
    pts, d, r = pts[keep], d[keep], r[keep]
    if len(pts) < 8:
        return None
    n = d / r[:, None]
    s = np.linspace(-reach, 2.0 * reach, FRONT_PROFILE_SAMPLES)
    xs = (pts[:, :1] + s[None, :] * n[:, :1]).astype(np.float32)
    ys = (pts[:, 1:] + s[None, :] * n[:, 1:]).astype(np.float32)
    hgt, wid = frame.shape[:2]
    x0, x1 = max(int(np.floor(xs.min())), 0), min(int(np.ceil(xs.max())) + 2, wid)
    y0, y1 = max(int(np.floor(ys.min())), 0), min(int(np.ceil(ys.max())) + 2, hgt)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    crop = frame[y0:y1, x0:x1].astype(np.float32)
    bgc = model.image[y0:y1, x0:x1]
    mx, my = xs - np.float32(x0), ys - np.float32(y0)
    f = cv2.remap(crop, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    b = cv2.remap(bgc, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    needle = cv2.remap(np.ascontiguousarray(model.needle_mask[y0:y1, x0:x1]).view(np.uint8), mx, my,
                       cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    valid = (xs >= 0) & (xs <= wid - 1) & (ys >= 0) & (ys <= hgt - 1) & (needle == 0) & (b > 0)
    q = np.where(valid, f / np.maximum(b, np.float32(1e-6)), np.float32(np.nan))
    counts = valid.sum(axis=0)
    if (counts < 8).sum() > len(s) // 2:
        return None
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: no sample
        prof = np.nanmedian(q, axis=0)
    far, rim, inner = s > 1.25 * reach, (s > 0) & (s <= reach), s < 0
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        # only the gel's columns: nanpercentile goes column by column (~8 ms a frame on all)
        q25, q75 = np.nanpercentile(q[:, far], [25.0, 75.0], axis=0)
    gel = float(np.nanmedian(prof[far]))
    if not (np.isfinite(gel) and gel > 0) or not np.isfinite(prof[rim]).any():
        return None
    excess = float(np.nanmax(prof[rim])) / gel - 1.0
    departure = 1.0 - float(np.nanmedian(prof[inner])) / gel
    noise = float(np.nanmedian(q75 - q25)) / 1.349 / gel
    threshold = max(options.onset_contrast, options.onset_noise_k * noise)
    if not (math.isfinite(excess) and math.isfinite(departure) and math.isfinite(threshold)):
        return None
    front = excess > threshold and excess > departure
    return {"front": bool(front), "excess": excess, "departure": departure,
            "threshold": threshold, "reach_px": reach}  # fmt: skip


def _seen_radius(m: FrameMeasure | None, blob: Blob | None) -> float:
    """Equivalent radius (px) of what a frame showed: its outline, else its ellipse, else
    its blob; 0 when it showed nothing."""
    if m is not None and math.isfinite(m.area_px2) and m.area_px2 > 0:
        return math.sqrt(m.area_px2 / math.pi)
    if m is not None and m.ellipse is not None:
        return math.sqrt(m.ellipse.a_px * m.ellipse.b_px)
    return blob.radius_px if blob is not None else 0.0


class _MovieTracker:
    """The per-movie state machine: pre-roll, tracking, onset and collapse (steps 1, 11-13).

    Feed it the frames in order with :meth:`feed`; :meth:`result` builds the table.
    ``rows[i]`` is frame i's row.
    """

    def __init__(
        self,
        opts: SegmentOptions,
        *,
        fps: float,
        mm_per_px: float,
        offset_xy: tuple[int, int] = (0, 0),
        onset_frame: int | None = None,
        end_frame: int | None = None,
        robust_only: bool = False,
        frames_csv: str | Path | None = None,
        outlines_npz: str | Path | None = None,
        clock=None,
    ) -> None:
        self.opts, self.fps, self.mm_per_px = opts, fps, mm_per_px
        self.clock = clock  # a cavrheo.video.FrameClock: time_s from the frames' stamps
        self.offset = np.array(offset_xy, dtype=np.float64)
        self.onset_override, self.end_override = onset_frame, end_frame
        self.robust_only = robust_only
        # Rows and outlines leave memory once settled (see settle); with paths they
        # are streamed to those files, else kept as typed tables.
        self.rows = FrameRows([*FRAME_COLUMNS, *EXTRA_COLUMNS], int_columns=("detected", "clipped"),
                              csv_path=frames_csv)  # fmt: skip
        self.outlines_npz = outlines_npz
        self.outlines = FrameOutlines(None if outlines_npz is None else Path(outlines_npz).parent)
        self.model: BackgroundModel | None = None
        self.onset: int | None = None
        self.collapse: int | None = None
        self.qc = _QCKeeper(opts.n_qc_frames, offset_xy)
        self._acc: np.ndarray | None = None  # the pre-roll sum (float32), once summed
        self._pre_frames: list[np.ndarray] = []  # pre-roll frames not yet in it
        self._needle: NeedleProfiles | None = None  # the bar followed (step 1b)
        self._needle_px: float | None = None  # its offset in the last frame followed (px)
        self._needle_at = -2  # the index of that frame
        self._index = -1  # the frame being measured (feed)
        self._base_model: BackgroundModel | None = None  # the model with the bar unmoved
        self._pre_roll_exclude = _NeedleMaskCache(opts.needle_contrast)
        self._n_acc = 0
        self._prior: EllipseFit | PolarOutline | None = None
        self._size_px = 0.0  # equivalent radius of the last good outline
        self._seen_px = 0.0  # equivalent radius of the last frame's outline or blob (0: none)
        self._growth_px = 0.0
        self._shift_px = 0.0  # expected change of the radius to the next frame (signed)
        self._step_px = 0.0  # change of the radius between the last two good frames
        self._level: float | None = None
        self._candidate: int | None = None  # first frame of the current detected run
        self._run_at: tuple | None = None  # (x, y, r) px of that run's last detection
        self._run_good = False  # whether that run holds a good frame
        self._gone: list[int] = []  # current run of gone frames
        self._unsure: list[int] = []  # frames since the last reliable outline
        self._lost: set[int] = set()  # frames of the current gone run whose outline is lost
        self._recent: deque = deque(maxlen=opts.n_confirm)  # (area, contrast) of good ones
        self._rim_noise: deque = deque(maxlen=opts.n_confirm)  # their rim noise (ratio)
        # Outline perimeter / its ellipse's perimeter of the last good unclipped frames: the
        # roughness a clipped frame's arc model cannot see (step 9).
        self._excess: deque = deque(maxlen=opts.n_confirm)
        # Where the last good outline ran past the frame: centre and directions (rad).
        self._exits: tuple[float, float, np.ndarray] | None = None
        self._reach_px = 0.0  # semi-axis of the last present, unmeasurable clipped frame
        self._present_area_px2 = 0.0  # ellipse area of that frame
        self._crossings: list[BorderCrossing] = []  # the rim at the border, followed
        # After the collapse (step 13b): the bubble before it (centre x, y, radius px, rim
        # contrast), the current run of rebound frames (index, measure) and whether it
        # was confirmed.
        self._before_collapse: tuple[float, float, float, float] | None = None
        self._rebound: list[tuple[int, FrameMeasure]] = []
        self._rebounding = False
        self._rejected: Blob | None = None  # the last blob measured and found no rebound
        self.polarity: dict = {}  # bright_bubble as set and as used (_segment_frames)
        # Step 12b: frames unsure only by their edge width, held until the next good frame
        # and the movie's blur are known: [index, the measure without that limit, the last
        # good frame before it (index, size px) or None, the next good frame (index,
        # centre x, y, size px, rim contrast) or None]; (growth px / frame, edge width px)
        # of the good frames, how many grew by less than their edge width, and the blur
        # model they give (static width px, its sd px, exposure fraction) once known.
        self._held: list[list] = []
        self._blur_pairs: list[tuple[float, float]] = []
        self._n_slow = 0
        self._blur_model: tuple[float, float, float] | None = None
        self._last_good: tuple[int, float] | None = None
        # Step 12d: first frames unsure by min_semi_minor_px, held for the image-model fit
        # until the bubble's first good frame: [index, the measure, its patch (ratio,
        # light, needle, origin: small_bubble_patch)] (:meth:`_fit_first_frames`).
        self._tiny: list[list] = []
        # Step 14: front light, judged on the first 2 n_confirm + 1 good unclipped frames
        # (frame index, front_light_profile's record).
        self._front: list[tuple[int, dict]] = []

    # -- pre-roll ---------------------------------------------------------------------
    def _accumulate(self, frame: np.ndarray) -> None:
        # The onset grid summed on its own (exact integer sums, the same values as the
        # full sum's): the pre-roll's onset test reads it. The frames themselves are kept
        # (references, no copies) and summed once, when the background freezes
        # (_pre_roll_sum), not into an 8 MB float sum per frame.
        step = onset_step(frame.shape)
        grid = frame[::step, ::step]
        if self._n_acc == 0:
            self._acc_grid = grid.astype(np.float32)
        else:
            self._acc_grid += grid
        self._pre_frames.append(frame)
        self._n_acc += 1
        if self._n_acc >= self.opts.n_background:
            self._freeze()

    def _pre_roll_sum(self) -> np.ndarray | None:
        """The pre-roll frames kept since the last sum added to it (float32): the first
        frame as float32, then ``cv2.accumulate`` of each later one, the same operations
        on each pixel in the same order as a running sum, but over blocks of rows that
        stay in the cache (one pass over the frames and the sum, not one per frame)."""
        frames, acc = self._pre_frames, self._acc
        self._pre_frames = []
        if not frames:
            return acc
        first = acc is None
        if first:
            acc = np.empty(frames[0].shape, dtype=np.float32)
        rows = max(1, _SUM_BLOCK_BYTES // (4 * acc.shape[1]))
        for r0 in range(0, acc.shape[0], rows):
            block = acc[r0 : r0 + rows]
            later = frames
            if first:
                block[...] = frames[0][r0 : r0 + rows]  # = astype(np.float32)
                later = frames[1:]
            for frame in later:
                cv2.accumulate(frame[r0 : r0 + rows], block)  # in place
        return acc

    def _freeze(self) -> None:
        self._acc = self._pre_roll_sum()
        self.model = build_background(
            np.divide(self._acc, np.float32(self._n_acc), out=self._acc),  # no 2nd full frame
            n_frames=self._n_acc,
            needle_contrast=self.opts.needle_contrast,
            needle_margin_px=self.opts.needle_margin_px,
            min_light_fraction=self.opts.min_light_fraction,
        )
        self._acc = None
        # Camera shake (step 1b): the needle bar is followed across its normal, up to 3 %
        # of the frame's short side, and the mask moves with it.
        self._base_model = self.model
        self._needle = needle_profiles(self.model, max(4.0, 0.03 * min(self.model.image.shape)))
        # The onset detector's reference on the frozen background, computed once.
        self._onset_ref = _onset_reference(self.model.small, self.opts.min_light_fraction,
                                           self.model.small_mask)  # fmt: skip

    def _pre_roll(self, index: int, frame: np.ndarray) -> bool:
        """Step 1: True when the frame was used as background (no bubble yet)."""
        if self.onset_override is not None:
            if index < self.onset_override:
                if self.model is None:
                    self._accumulate(frame)
                self.rows.append(self._row(index, None, "no_bubble"))
                return True
            if self.model is None:
                self._freeze()
            if index == self.onset_override:
                self.onset = self._candidate = index
            return False
        if self.model is not None:
            return False
        blob = None
        if self._n_acc > 0:  # accumulating (the model is not frozen yet)
            small = self._acc_grid / np.float32(self._n_acc)  # = the full sum's grid / n
            blob = _blob(frame, small, self.opts.onset_contrast,
                         min_light_fraction=self.opts.min_light_fraction,
                         onset_noise_k=self.opts.onset_noise_k,
                         exclude=self._pre_roll_exclude(small))  # fmt: skip
        if blob is None:
            self._accumulate(frame)
            self.rows.append(self._row(index, None, "no_bubble"))
            return True
        self._freeze()
        return False

    def _follow_needle(self, frame: np.ndarray) -> None:
        """Step 1b: the needle mask follows the bar when the camera moved it by more than
        half the mask's margin (a shift within that leaves the PSF tails covered).

        Called before the frame's mask is first used (a measurement, the border search),
        once a frame: a frame nothing is measured in (before the onset, no blob) leaves
        the mask unread, so it is not followed there. The search starts near the last
        frame's offset only when that frame was followed, else it tries every shift."""
        if self._needle is None or self._needle_at == self._index:
            return
        near = self._needle_px if self._needle_at == self._index - 1 else None
        self._needle_at = self._index
        prior = self._prior
        avoid = None if prior is None else (prior.cx_px, prior.cy_px, prior.a_px)
        offset = needle_offset(frame, self._needle, avoid, near)
        self._needle_px = offset
        if abs(offset) > 0.5 * self.opts.needle_margin_px:
            self.model = followed_needle(self._base_model, self._needle, offset)
        else:
            self.model = self._base_model

    def invert_background(self, top: float, integer: bool = False) -> None:
        """The frames fed so far as if inverted (``top - frame``, :func:`_inverted`): a
        dark-field movie found by :class:`_PolarityProbe` before any bubble was fed. The
        pre-roll sum, or the frozen background (rebuilt), are those of the inverted
        frames (``integer``: integer frames, whose frozen sum is recovered exactly)."""
        if self.model is None and self._n_acc > 0:  # accumulating
            n = np.float32(top * self._n_acc)
            self._acc = n - self._pre_roll_sum()
            self._acc_grid = n - self._acc_grid
            self._pre_roll_exclude.clear()
        elif self.model is not None:
            base = self._base_model if self._base_model is not None else self.model
            self._n_acc = n = base.n_frames
            if integer:  # the sum of integer frames is an integer: recovered exactly, so
                # the inverted mean is bit for bit that of the inverted frames
                total = np.rint(base.image.astype(np.float64) * n)
                self._acc = (top * n - total).astype(np.float32)
            else:
                self._acc = (np.float32(top) - base.image) * np.float32(n)
            self._freeze()

    # -- measuring --------------------------------------------------------------------
    def _measure(self, frame: np.ndarray) -> tuple[FrameMeasure | None, Blob | None]:
        """Step 11: cheap tracked path, robust path only when the cheap one is not ok."""
        m = None
        prior, opts = self._prior, self.opts
        if prior is not None and not self.robust_only:
            self._follow_needle(frame)
            m = measure_frame(
                frame,
                self.model,
                centre_xy_px=(prior.cx_px, prior.cy_px),
                radius_px=prior.a_px,
                prior=prior,
                band_px=max(4.0, 0.06 * prior.a_px, 2.0 * abs(self._shift_px)),
                band_shift_px=self._shift_px,
                level=self._level,
                n_level_passes=1,
                options=opts,
            )
        blob = None
        if m is None or not m.ok:
            blob = _blob(frame, self._onset_ref, opts.onset_contrast,
                         onset_noise_k=opts.onset_noise_k)  # fmt: skip
            # Robust path from the tracked centre first (a bubble larger than the frame
            # leaves the blob detector only a part of it), then from the blob.
            # The search reaches as far as the clipped bubble was last seen while present.
            reach = 0.0 if prior is None else max(prior.a_px, self._reach_px)
            starts = [] if prior is None else [((prior.cx_px, prior.cy_px), reach)]
            if blob is not None:
                radius = max(blob.radius_px, prior.a_px if prior is not None else 0.0)
                starts.append(((blob.cx_px, blob.cy_px), radius))
            robust, reached = None, 0.0
            for centre, radius in starts:
                if robust is not None and _repeats_start(robust, centre, radius, reached):
                    break  # the blob is the region the tracked centre's rays measured
                reached = radius
                self._follow_needle(frame)
                robust = measure_frame(frame, self.model, centre_xy_px=centre, radius_px=radius,
                                       options=opts, path="robust")  # fmt: skip
                m = robust if m is None else self._pick(m, robust)
                if m.ok and not self._fallen(m):
                    break
            if prior is None and blob is not None and blob.hull is not None and m is not None:
                m = self._from_hull(frame, blob, m)
            m = self._at_run(frame, prior, m)
        return m, blob

    def _from_hull(self, frame: np.ndarray, blob: Blob, m: FrameMeasure) -> FrameMeasure:
        """No tracked outline yet (the onset), and the rays from the blob's centre found
        the edge on fewer than ``min_coverage`` of them (the origin is not inside the
        bubble: the largest dark region is one arc of a thick ring the bright centre and
        the needle cut, its box centre on the ring or beyond it): the frame is measured
        from the centre of the hull of the dark regions about it (:func:`_blob_hull`)."""
        if m.ok or not m.valid_fraction < self.opts.min_coverage:
            return m
        self._follow_needle(frame)
        there = measure_frame(frame, self.model, centre_xy_px=blob.hull[:2],
                              radius_px=blob.hull[2], options=self.opts, path="robust")  # fmt: skip
        return self._pick(m, there)

    def _at_run(self, frame: np.ndarray, prior, m: FrameMeasure | None) -> FrameMeasure | None:
        """Before the onset, without a tracked outline, when the frame's measure is not
        good and lies elsewhere (or there is none): the frame is measured where the
        current run's last (unsure) detection was, and that measure wins if it has an
        ellipse. The blob detector takes the largest dark region, which may be something
        else (a fibre drifting across the field) while the bubble is still small."""
        if prior is not None or self.onset is not None or self._run_at is None:
            return m
        if m is not None and m.ok:
            return m
        x, y, r = self._run_at
        shape = None if m is None else (m.shape_fit or m.ellipse)
        if not r > 0 or (
            shape is not None
            and self._same_place((shape.cx_px, shape.cy_px, _equivalent_radius(shape)))
        ):
            return m
        self._follow_needle(frame)
        there = measure_frame(frame, self.model, centre_xy_px=(x, y), radius_px=r,
                              options=self.opts, path="robust")  # fmt: skip
        return there if there.ellipse is not None or m is None else m

    def _rank(self, m: FrameMeasure) -> int:
        """2: a measure of the tracked bubble; 1: evidence that it is there, clipped and
        unmeasurable (:meth:`_present`); 0: anything else (a remnant, a part of it)."""
        if m.ok and not self._fallen(m):
            return 2
        return 1 if self._present(m) else 0

    def _pick(self, a: FrameMeasure, b: FrameMeasure) -> FrameMeasure:
        """The better of two measures of one frame: a measure of the tracked bubble before
        evidence of it before anything else (e.g. the robust ellipse of one dark crescent of
        a bubble larger than the frame, seen from a blob inside the crescent), then
        :func:`_better`."""
        if self._recent:
            ra, rb = self._rank(a), self._rank(b)
            if ra != rb:
                return a if ra > rb else b
        return _better(a, b)

    def _row(self, index: int, m: FrameMeasure | None, quality: str) -> dict:
        mm = self.mm_per_px
        row = dict.fromkeys(FRAME_COLUMNS, math.nan)
        row.update(frame=index, time_s=index / self.fps, detected=0, clipped=0, quality=quality)
        row.update(fit_residual_px=math.nan, method="", measures="none",
                   visible_fraction=math.nan, edge_noise_px=math.nan, r_eff_sd_mm=math.nan)  # fmt: skip
        if m is None:
            return row
        row["method"] = f"rays-{m.path}"
        shape = m.shape_fit if m.shape_fit is not None else m.ellipse
        if shape is not None:
            row["fit_residual_px"] = m.ellipse.residual_px
            row["centroid_x_mm"] = (shape.cx_px + self.offset[0]) * mm
            row["centroid_y_mm"] = (shape.cy_px + self.offset[1]) * mm
            row.update(visible_fraction=m.visible_fraction, edge_noise_px=m.edge_noise_px)
        if m.quality in ("ok", "clipped", "unsure"):
            row.update(detected=1, quality=m.quality, clipped=int(m.clipped))
        if m.ok:
            row.update(area_mm2=m.area_px2 * mm**2, perimeter_mm=m.perimeter_px * mm,
                       r_eff_mm=m.r_eff_px * mm, r_eff_sd_mm=m.r_eff_sd_px * mm,
                       measures=m.measures)  # fmt: skip
            if m.measures in ("outline+ellipse", "ellipse"):
                e = m.ellipse
                row.update(major_mm=2 * e.a_px * mm, minor_mm=2 * e.b_px * mm,
                           ar=e.a_px / e.b_px, angle_deg=e.angle_deg)  # fmt: skip
        return row

    # -- the state machine ------------------------------------------------------------
    def feed(self, index: int, frame: np.ndarray) -> None:
        """Measure frame ``index`` (frames must come in order, from 0)."""
        if self.collapse is None and self.end_override is not None:
            if index >= self.end_override:
                self.collapse = self.end_override
        if self.collapse is not None:
            self._after_collapse(index, frame)
            return
        if self._pre_roll(index, frame):
            return
        self._index = index  # the needle is followed once its mask is needed (_follow_needle)
        m, blob = self._measure(frame)
        if m is not None and m.ok and self._recent:
            area_ref = self._area_ref()
            if m.area_px2 < self.opts.collapse_area_fraction * area_ref and not self._shrinks(m):
                # The area fell (step 13): a remnant, or a part of a bubble larger than
                # the frame, not the tracked bubble; the last good areas stay the reference.
                m = replace(m, ok=False, quality="unsure", measures="none",
                            reason=f"area {m.area_px2:.0f} px2 < {self.opts.collapse_area_fraction}"
                            f" x recent {area_ref:.0f}")  # fmt: skip
                self._lost.add(index)  # not the bubble's outline (where a collapse starts)
        elif m is not None and m.bridged_share > 0 and m.ellipse is not None and self._recent:
            # Unsure because the ellipse bridges most of it: a remnant too when even the
            # ellipse's area fell (as a measured outline's would, above).
            area_ref = self._area_ref()
            if (
                math.pi * m.ellipse.a_px * m.ellipse.b_px
                < self.opts.collapse_area_fraction * area_ref
            ):
                self._lost.add(index)
            elif m.bridged_share > 1.0 - self.opts.min_coverage:
                # Edge points on less than min_coverage of the ellipse: the remnant's lines
                # of a bubble that collapsed, not its outline (the ellipse of crack lines).
                m = replace(m, outline_lost=True)
                self._lost.add(index)
        if m is not None and m.ok and self._size_px > 0:
            size = math.sqrt(m.area_px2 / math.pi)
            limit = 2.0 * self._size_px + 3.0 * self._growth_px + 5.0
            if size > limit:
                # No bubble doubles its radius between frames beyond its growth: this is
                # not the tracked bubble (e.g. noise fitted after the collapse).
                m = replace(m, ok=False, quality="unsure", measures="none", outline_lost=True,
                            reason=f"size jump {size:.0f} px > {limit:.0f} px")  # fmt: skip
        if m is not None and m.ok and not m.clipped and m.ellipse is not None:
            m = self._motion_blur_check(m)
        self._seen_px = _seen_radius(m, blob)
        if m is not None and m.ok and m.clipped and self._excess:
            # The arc model is an ellipse or a circle: its perimeter lacks the outline's
            # roughness, measured on the last unclipped frames (perimeter over that of their
            # ellipse); R_eff = 2A/P of the rough outline.
            excess = max(_np_median(np.array(self._excess)), 1.0)
            m = replace(m, perimeter_px=m.perimeter_px * excess, r_eff_px=m.r_eff_px / excess)
        presence = self._presence(index, frame, m)
        row = self._row(index, m, "no_bubble" if self.onset is None else "lost")
        if not row["detected"] and presence:
            row.update(detected=1, quality="unsure")  # the clipped bubble is there
        if not row["detected"] and blob is not None and self._candidate is not None:
            # A tracked bubble still visible as a dark blob but without a measurable
            # outline (e.g. the motion-blurred frame of the collapse) is still there.
            row.update(detected=1, quality="unsure")
            row.update(centroid_x_mm=(blob.cx_px + self.offset[0]) * self.mm_per_px,
                       centroid_y_mm=(blob.cy_px + self.offset[1]) * self.mm_per_px)  # fmt: skip
        self.rows.append(row)
        if m is not None and m.ellipse is not None and len(m.points_xy):
            self.outlines.append((index, (m.points_xy + self.offset).astype(np.float32)))
        self._advance(index, frame, m, row, presence)

    def _motion_blur_check(self, m: FrameMeasure) -> FrameMeasure:
        """An edge wider than the plain width limit (``max_edge_width_fraction`` b, at
        least 1.5 px) passes only where the fitted profile placed it (step 6b) and the
        bubble grew by less than that width since the previous frame: blur that growth
        cannot have smeared is the optics', which the profile models. A bubble that grows
        by more than its edge width in a frame may be motion-blurred, which the profile's
        Gaussian does not model; a first frame after one that showed nothing carries no
        evidence of its growth and keeps its measure (the
        demo's E_8000_b3 onset + 1, b = 23 px, growing 13 px a frame: -0.9 % in R_eff,
        and -7 % in its growth law's R0)."""
        limit = _plain_width_limit(m.ellipse.b_px, self.opts)
        if not m.edge_width_px > limit:
            return m
        if not self._seen_px > 0:
            return m  # the previous frame showed nothing: no evidence of the growth
        growth = math.sqrt(m.area_px2 / math.pi) - self._seen_px
        if abs(growth) < m.edge_width_px:
            return m
        return replace(m, ok=False, quality="unsure", measures="none", blurred=m,
                       reason=f"edge width {m.edge_width_px:.1f} px > {limit:.1f} (blurred) while"
                       f" the radius moved {growth:.1f} px since the last frame")  # fmt: skip

    def _advance(self, index, frame, m: FrameMeasure | None, row: dict, presence: str) -> None:
        good = m is not None and m.ok
        if self.onset is None:
            # Onset counts every frame with an outline (an unsure, motion-blurred first
            # frame is still the first frame of the bubble); tracking needs good ones.
            # The run must stay in one place (a detection elsewhere starts a new run) and
            # hold a good frame: a drifting gel particle or a speck, seen as an unsure
            # dark blob for a few frames, is no onset.
            here = self._detection_at(row, m)
            if not row["detected"] or not self._same_place(here):
                self._candidate, self._prior, self._growth_px = None, None, 0.0
                self._shift_px, self._run_at, self._run_good = 0.0, None, False
                self.qc.clear()
                self._held, self._tiny, self._front = [], [], []
                if not row["detected"]:
                    return
            self._candidate = index if self._candidate is None else self._candidate
            self._run_at, self._run_good = here, self._run_good or good
            if index - self._candidate + 1 >= self.opts.n_confirm and self._run_good:
                self.onset = self._candidate
        if not good and m is not None and m.blurred is not None:
            self._held.append([index, m.blurred, self._last_good if self._recent else None, None])
        if not good and m is not None and m.small is not None and not self._recent:
            # Step 12c: a first frame below min_semi_minor_px is judged as step 12b's are
            self._held.append([index, m.small, None, None])
        if not good and not self._recent and self.opts.fit_small_bubbles:
            self._hold_first_frame(index, frame, m)
        if good:
            size = math.sqrt(m.area_px2 / math.pi)
            if not self._recent and self._tiny:
                self._fit_first_frames(index, frame, m, size)
            self._step_px = 0.0 if self._prior is None else size - self._size_px
            self._static_blur(index, m, size, self._prior is not None)
            self._growth_px = max(self._step_px, 0.0)
            self._shift_px = self._growth_px
            self._size_px = size
            self._prior = m.outline if m.outline is not None else m.shape_fit
            self._level = m.level
            self._recent.append((m.area_px2, m.rim_contrast))
            if math.isfinite(m.rim_noise):
                self._rim_noise.append(m.rim_noise)
            if not m.clipped and m.shape_fit is not None:
                perim = ellipse_area_perimeter_px(m.shape_fit.a_px, m.shape_fit.b_px)[1]
                self._excess.append(m.perimeter_px / perim)
            if (
                not m.clipped
                and self.opts.front_rim_reach > 0
                and len(self._front) < (2 * self.opts.n_confirm + 1)
            ):
                check = front_light_profile(frame, self.model, m, self.opts)
                if check is not None:
                    self._front.append((index, check))
            self._gone, self._unsure = [], []
            self._lost.clear()
            self._reach_px = self._present_area_px2 = 0.0
            if m.clipped:
                self._remember_crossings(frame, m.shape_fit or m.ellipse)
            else:
                self._exits, self._crossings = None, []
            self.qc.offer(index, self._candidate, frame, row, m, self.model)
            return
        if presence == "arcs" and self._recent:
            # The search follows the arcs of a clipped bubble (prior, reach, exits);
            # sizes and areas stay the last good ones.
            shape = m.shape_fit or m.ellipse
            if not (isinstance(self._prior, PolarOutline) and self._prior.feature):
                self._shift_px = _equivalent_radius(shape) - _equivalent_radius(self._prior)
                self._prior = shape
            # (An outline with tips keeps its own prior: its arc model, an ellipse, is not
            # its shape, and a band about it would cut the tips.)
            self._reach_px = shape.a_px
            self._present_area_px2 = math.pi * m.ellipse.a_px * m.ellipse.b_px
            self._remember_crossings(frame, shape)
        if self.onset is None or self.end_override is not None:
            return
        gone = self._is_gone(m)
        if presence:
            # Larger than the frame: there, just not measurable; it may come back into view.
            self._gone = []
            return
        if not self._recent and m is not None and m.ellipse is not None and not m.outline_lost:
            # Before its first good frame a bubble still too small or too blurred to
            # measure is there all the same: no run of such frames is a collapse.
            self._gone = []
            return
        self._unsure.append(index)
        self._gone = [*self._gone, index] if gone else []
        if m is None or m.outline_lost or (gone and (self._ellipse_fell(m) or self._at_noise(m))):
            # (an ellipse below collapse_area_fraction of the bubble's area, e.g. that of a
            # crack network the frame border clips: a remnant, where the collapse starts;
            # or one whose rim stands no more out of the noise than the search for a rim
            # makes noise alone stand out: the gel after the bubble vanished)
            self._lost.add(index)
        if len(self._gone) >= self.opts.n_confirm:
            self._set_collapse(self._gone)
        elif len(self._unsure) >= self.opts.max_unsure_run:
            self._set_collapse(self._unsure)

    # -- step 12b: frames blurred for their size ----------------------------------------
    def _static_blur(self, index: int, m: FrameMeasure, size: float, has_step: bool) -> None:
        """A good frame: the next good frame of the held frames that have none yet; until
        ``2 n_confirm + 1`` of them grew by less than their edge width, its growth per
        frame since the last good frame and its edge width are evidence of the movie's
        blur (:meth:`_take_back`)."""
        if self._blur_model is None and has_step and self._last_good is not None:
            growth = abs(self._step_px) / max(index - self._last_good[0], 1)
            self._blur_pairs.append((growth, m.edge_width_px))
            self._n_slow += growth < m.edge_width_px
        self._last_good = (index, size)
        if not self._held:
            return
        shape = m.shape_fit or m.ellipse
        for held in self._held:
            if held[3] is None:
                held[3] = (index, shape.cx_px, shape.cy_px, size, m.rim_contrast)
        if self._blur_model is not None or self._n_slow >= 2 * self.opts.n_confirm + 1:
            self._take_back(final=False)

    def _movie_blur(self) -> tuple[float, float, float] | None:
        """The movie's blur from its good frames: the 25-75 % edge width of a Gaussian edge
        of sd s smeared over L px is ~``1.349 sqrt(s^2 + L^2 / 12)``, and the smear is the
        growth g per frame times the exposure's fraction e of the frame interval, so
        ``W^2 = W0^2 + (1.349^2 / 12) e^2 g^2``: a least-squares line of W^2 against g^2
        gives the static width W0 (intercept), the sd of the widths about it, and e from
        the slope plus two standard errors (an upper bound: a movie whose edges do not
        widen with the growth has e ~ 0). None before ``n_confirm`` frames."""
        if len(self._blur_pairs) < self.opts.n_confirm:
            return None
        g, w = np.array(self._blur_pairs).T
        x, y = g * g, w * w
        slope, icpt, slope_hi = 0.0, float(np.mean(y)), 0.0
        if len(x) >= 3 and np.ptp(x) > 0:
            slope, icpt = (float(v) for v in np.polyfit(x, y, 1))
            resid = y - (icpt + slope * x)
            se = math.sqrt(float(resid @ resid) / (len(x) - 2) / float(((x - x.mean()) ** 2).sum()))
            slope_hi = max(slope + 2.0 * se, 0.0)
        w0 = math.sqrt(icpt if icpt > 0 else float(np.min(y)))
        s_w = MAD_TO_SD * _np_median(np.abs(w - np.sqrt(np.maximum(icpt + slope * x, 0.0))))
        return w0, s_w, math.sqrt(slope_hi / (1.349**2 / 12.0))

    def _take_back(self, final: bool) -> None:
        """Step 12b: a held frame (unsure only by its edge width: the plain limit
        ``max_edge_width_fraction`` b, or the motion-blur check) is measured after all
        when the movie's blur (:meth:`_movie_blur`: static width W0, exposure fraction e)
        says its edge is not smeared beyond W0 (the motion-blur check's own bound, growth
        within the edge width): ``e g <= W0`` with g its growth per frame to its good
        neighbours, and its width within ``1.349 sqrt(s0^2 + W0^2 / 12) + 3 sd``; when
        the static blur's bias on the outline, of order ``(s0 / b)^2`` (s0 = W0 / 1.349; a
        blurred curved edge's half level moves by ``s^2 kappa / 2``, the rim's sample
        alike), is within ``max_clipped_r_eff_sd_fraction`` (the bound on R_eff's stated
        sd: a small rim under the measured blur reads +1-3 % at s0 / b 0.12-0.14; the
        frame's own width in place of W0 took redteam3 first frames reading -2 to -4 %,
        docs/notes/vision.md, twelfth session); and
        when it is the bubble between them: its size between theirs, its centre within
        that growth plus W0 of the next one's, its rim contrast at least
        ``collapse_contrast_fraction`` of that one's. The tracking never used these
        frames, and does not now. ``final`` (collapse, end of the movie): the blur from
        at least ``n_confirm`` good frames; frames without a next good frame stay unsure."""
        if not self._held:
            return
        if self._blur_model is None:
            self._blur_model = self._movie_blur()
        if self._blur_model is None:
            if final:
                self._held = []
            return
        w0, s_w, e = self._blur_model
        limit = w0 * math.sqrt(1.0 + 1.349**2 / 12.0) + 3.0 * s_w
        for index, h, before, after in self._held:
            if after is None:
                continue
            g_index, gx, gy, g_size, g_contrast = after
            shape = h.shape_fit or h.ellipse
            size = math.sqrt(h.area_px2 / math.pi)
            growth = (g_size - size) / (g_index - index)
            if before is not None:
                growth = max(growth, (size - before[1]) / (index - before[0]))
            if (
                e * growth <= w0
                and (w0 / 1.349 / shape.b_px) ** 2 <= self.opts.max_clipped_r_eff_sd_fraction
                and h.edge_width_px <= limit
                and (before is None or before[1] <= size)
                and size <= g_size
                and math.hypot(shape.cx_px - gx, shape.cy_px - gy) <= g_size - size + w0
                and h.rim_contrast >= self.opts.collapse_contrast_fraction * g_contrast
            ):
                self.rows[index] = self._row(index, h, "lost")
        self._held = [] if final else [held for held in self._held if held[3] is None]

    # -- step 12d: first frames below the size floor, by an image-model fit ---------------
    def _hold_first_frame(self, index: int, frame: np.ndarray, m: FrameMeasure | None) -> None:
        """Before the bubble's first good frame: a frame unsure by ``min_semi_minor_px``
        (among other reasons of the outline method, which the image fit does not use) with
        an outline, not lost, keeps its patch (:func:`small_bubble_patch`) for
        :meth:`_fit_first_frames`."""
        if m is None or m.ok or m.ellipse is None or m.outline_lost or m.clipped:
            return
        if not any(r.startswith("too small ") for r in m.reason.split("; ")):
            return
        sigma = m.edge_width_px / 1.349 if math.isfinite(m.edge_width_px) else 1.0
        patch = small_bubble_patch(frame, self.model, m.ellipse, max(sigma, 0.5), self.opts)
        if patch is not None:
            self._tiny.append([index, m, patch])

    def _fit_first_frames(self, index: int, frame, good: FrameMeasure, size: float) -> None:
        """Step 12d: at the bubble's first good frame, each held first frame is measured
        by :func:`fit_small_bubble` (the blur started from this frame's edge width / 1.349)
        and taken when the fit's own R_eff sd is within ``max_clipped_r_eff_sd_fraction``
        of R_eff, its semi-minor axis below ``min_semi_minor_px`` (larger blobs are the
        outline method's), and it is the bubble before this frame: its equivalent radius
        not above this one's, its centre within that growth plus this frame's edge width
        of this one's, its rim contrast at least ``collapse_contrast_fraction`` of this
        one's. The model must first describe this movie's bubble: fitted to this good frame
        too, its R_eff within 3 combined sds (the fit's and the frame's stated one) of the
        outline method's (a lens whose look the model does not have, e.g. a rim-to-centre
        ramp, reads 2-5 % high at PSF 1-1.4 px with a stated sd under 1 %; at b 9-14 px
        the good frame shows that bias too). Its row: quality ``ok``, ``method`` ``image-fit``, ``measures``
        ``outline`` (A, P, R_eff of the fitted ellipse; not its axes and AR: their sd,
        0.01-0.06 on redteam4's first frames, is that of a 5 px blob, and an AR 0.02 off
        moved an AR-minimum time from -0.14 to -0.54 frame). The tracking never
        uses these frames; the onset does not move (they were detections)."""
        held, self._tiny = self._tiny, []
        shape = good.shape_fit or good.ellipse
        width = good.edge_width_px if math.isfinite(good.edge_width_px) else 0.0
        sigma = max(width / 1.349, 0.5)
        held = [h for h in held if h[0] < index]
        if not held or good.clipped:
            return
        patch = small_bubble_patch(frame, self.model, good.ellipse, sigma, self.opts)
        check = None if patch is None else fit_small_bubble(*patch, good.ellipse, sigma)
        if check is None or not abs(check.r_eff_px - good.r_eff_px) <= 3.0 * math.hypot(
            check.r_eff_sd_px, good.r_eff_sd_px if math.isfinite(good.r_eff_sd_px) else 0.0
        ):
            return
        for i, m, patch in held:
            fit = fit_small_bubble(*patch, m.ellipse, sigma)
            if fit is None:
                continue
            e = fit.ellipse
            radius = math.sqrt(fit.area_px2 / math.pi)
            if not (
                fit.r_eff_sd_px <= self.opts.max_clipped_r_eff_sd_fraction * fit.r_eff_px
                and e.b_px < self.opts.min_semi_minor_px
                and radius <= size
                and math.hypot(e.cx_px - shape.cx_px, e.cy_px - shape.cy_px)
                <= size - radius + width
                and fit.rim_contrast >= self.opts.collapse_contrast_fraction * good.rim_contrast
            ):
                continue
            fm = replace(m, ok=True, reason="", quality="ok", area_px2=fit.area_px2,
                         perimeter_px=fit.perimeter_px, r_eff_px=fit.r_eff_px, ellipse=e,
                         shape_fit=e, r_eff_sd_px=fit.r_eff_sd_px, measures="outline",
                         ellipse_ok=False, small=None, blurred=None)  # fmt: skip
            row = self._row(i, fm, "lost")
            row["method"] = "image-fit"
            self.rows[i] = row
            self._held = [h for h in self._held if h[0] != i]  # not step 12c's too

    def _ellipse_fell(self, m: FrameMeasure) -> bool:
        """The measure's ellipse area is below ``collapse_area_fraction`` of the bubble's,
        and it is not the bubble shrinking in view (it was already shrinking between its
        last two good frames, and this ellipse is concentric with it: :meth:`_shrinks`'
        centre test, :meth:`_in_place_of_shrinking`)."""
        if not self._recent or m.ellipse is None:
            return False
        if math.pi * m.ellipse.a_px * m.ellipse.b_px >= (
            self.opts.collapse_area_fraction * self._area_ref()
        ):
            return False
        return not self._in_place_of_shrinking(m)

    def _at_noise(self, m: FrameMeasure) -> bool:
        """The measure's rim contrast fell to the noise: below ``rim_noise_k`` times the
        per-sample noise beside the rim, the larger of this frame's and the median of the
        last good frames' (step 4's own gate, against the noise measured where the
        tracked rim was read). Noise alone passes step 4's gate in this frame when the
        outermost crossings and the darkest rim samples are picked out of it (an ellipse
        fitted to the gel after an elongated bubble vanished: 4.3-5.5 x its own noise,
        1.9-3.5 x the tracked rim's; redteam4), a bubble's rim (34-69 x there) does not: that frame has
        no outline of the bubble, where the collapse starts (:meth:`_set_collapse`)."""
        if not self._rim_noise or m.ellipse is None:
            return False
        noise = _np_median(np.array(self._rim_noise))
        if math.isfinite(m.rim_noise):
            noise = max(noise, m.rim_noise)
        return m.rim_contrast < self.opts.rim_noise_k * noise

    def _detection_at(self, row: dict, m: FrameMeasure | None) -> tuple | None:
        """Centre (px, in the analysed frame) and radius (px, 0 when unknown) of a
        detection before the onset; None without a centre."""
        x, y = row["centroid_x_mm"], row["centroid_y_mm"]
        if not (np.isfinite(x) and np.isfinite(y)):
            return None
        shape = None if m is None else (m.shape_fit or m.ellipse)
        radius = 0.0 if shape is None else _equivalent_radius(shape)
        return x / self.mm_per_px - self.offset[0], y / self.mm_per_px - self.offset[1], radius

    def _same_place(self, here: tuple | None) -> bool:
        """Whether a detection lies where the current pre-onset run's last one was: centres
        closer than the sum of their radii plus 3 px (unknown centres never split a run)."""
        last = self._run_at
        if here is None or last is None:
            return True
        return math.hypot(here[0] - last[0], here[1] - last[1]) <= here[2] + last[2] + 3.0

    def _fallen(self, m: FrameMeasure) -> bool:
        """A measured area below ``collapse_area_fraction`` of the recent areas (step 13)."""
        if not self._recent:
            return False
        return m.area_px2 < self.opts.collapse_area_fraction * self._area_ref()

    def _shrinks(self, m: FrameMeasure) -> bool:
        """A measured outline whose area fell is still the tracked bubble when that was
        already shrinking between its last two good frames and this outline is a good
        ellipse concentric with it (centre within ``max(4 px, 0.06 a)``, the tracking
        band's width without growth; rim contrast kept): a bubble collapsing in view, not
        a remnant or a part of it."""
        if not self._recent or not m.ellipse_ok or not self._in_place_of_shrinking(m):
            return False
        contrast_ref = _np_median(np.array([c for _, c in self._recent]))
        return m.rim_contrast >= self.opts.collapse_contrast_fraction * contrast_ref

    def _in_place_of_shrinking(self, m: FrameMeasure) -> bool:
        """The bubble was shrinking between its last two good frames and this measure's
        shape is concentric with it (centre within ``max(4 px, 0.06 a)``)."""
        prior = self._prior
        if self._step_px >= 0 or prior is None:
            return False
        shape = m.shape_fit or m.ellipse
        band = max(4.0, 0.06 * prior.a_px)
        return math.hypot(shape.cx_px - prior.cx_px, shape.cy_px - prior.cy_px) <= band

    def _area_ref(self) -> float:
        """The tracked bubble's area, px2: the median of the last good frames', or that of
        the last frame where it was present by its arcs (:meth:`_present`) when larger (a
        bubble that grew on past the frame)."""
        return max(_np_median(np.array([a for a, _ in self._recent])), self._present_area_px2)

    def _present(self, m: FrameMeasure | None) -> bool:
        """Evidence that the tracked bubble is there, past the frame border, in a frame that
        cannot be measured (too little of it inside, an uncertain arc model).

        A remnant or a part of the bubble seen from inside it does not give all of it:

        - an outline (not lost) that the frame clips, whose model runs past the border;
        - not gone (:meth:`_is_gone`): its area and rim contrast are the tracked bubble's;
        - no size jump: radius at most ``2 x last + 3 x last growth + 5`` px (as for a
          measured frame);
        - where the last good outline ran past the frame, this one does too (at least half
          of those directions from its centre), as a bubble that stays or grows does.
        """
        if m is None or m.outline_lost or not m.clipped or m.ellipse is None:
            return False
        if not self._recent:
            return True  # no good frame yet to compare with
        shape = m.shape_fit or m.ellipse
        if not m.visible_fraction < 1.0 or self._is_gone(m):
            return False
        seen = max(self._size_px, _equivalent_radius(self._prior))
        if _equivalent_radius(shape) > 2.0 * seen + 3.0 * self._growth_px + 5.0:
            return False
        if self._exits is None:
            return True
        cx, cy, theta = self._exits
        r = shape.radius_along(cx, cy, theta)
        out = _outside(cx + r * np.cos(theta), cy + r * np.sin(theta), self.model.image.shape)
        return bool(out.mean() >= 0.5)

    def _presence(self, index: int, frame: np.ndarray, m: FrameMeasure | None) -> str:
        """Why a frame without a good measure still holds the tracked bubble, clipped:
        ``arcs`` (:meth:`_present`), ``border`` (its rim still reaches the frame border
        where the tracked outline left it, :func:`find_border_edges`, at at least half of
        the places followed since the last frame with an outline), or ``""`` (none)."""
        if self._candidate is None or self.end_override is not None or (m is not None and m.ok):
            return ""
        if self._present(m):
            return "arcs"
        if not self._crossings:
            return ""
        found = self._border_edges(frame, self._crossings)
        self._crossings = [c for c in found if c is not None]
        return "border" if 2 * len(self._crossings) >= len(found) else ""

    def _border_edges(self, frame: np.ndarray, crossings: list) -> list:
        """:func:`find_border_edges` with the tracking band of the cheap path."""
        band = max(4.0, 0.06 * self._prior.a_px, 2.0 * abs(self._shift_px))
        self._follow_needle(frame)
        return find_border_edges(frame, self.model, crossings, band_px=band, level=self._level)

    def _remember_crossings(self, frame: np.ndarray, shape: EllipseFit) -> None:
        """Where the outline seen in this frame (good, or present by its arcs) leaves the
        frame, and where its rim is seen to reach the border there: the places that
        :meth:`_presence` follows when nothing else is seen."""
        self._exits = _exit_directions(shape, frame.shape)
        found = self._border_edges(frame, border_crossings(shape, frame.shape))
        self._crossings = [c for c in found if c is not None]

    def _is_gone(self, m: FrameMeasure | None) -> bool:
        """Step 13: the bubble vanished or broke up in this frame."""
        if m is None or m.ellipse is None or m.outline_lost:
            return True
        if not self._recent:
            return False
        area_ref = self._area_ref()
        contrast_ref = _np_median(np.array([c for _, c in self._recent]))
        area = math.pi * m.ellipse.a_px * m.ellipse.b_px
        return (
            area < self.opts.collapse_area_fraction * area_ref
            or m.rim_contrast < self.opts.collapse_contrast_fraction * contrast_ref
        )

    def _set_collapse(self, run: list[int]) -> None:
        """The collapse is the run's first frame without an outline of the bubble (none, a
        lost one, or one of a remnant below ``collapse_area_fraction`` of the recent area),
        else its first frame; nothing is reported from it on."""
        self._take_back(final=True)
        no_outline = [
            i for i in run if i in self._lost or not np.isfinite(self.rows[i]["fit_residual_px"])
        ]
        self.collapse = no_outline[0] if no_outline else run[0]
        for i in range(self.collapse, len(self.rows)):
            self.rows[i] = self._row(i, None, "collapsed")
        self.outlines.drop_from(self.collapse)
        self.qc.drop_from(self.collapse)
        if self.opts.measure_rebounds and self._recent and self._prior is not None:
            contrast = _np_median(np.array([c for _, c in self._recent]))
            reach = max(self._size_px, _equivalent_radius(self._prior))
            self._before_collapse = (self._prior.cx_px, self._prior.cy_px, reach, contrast)
        # A rebound is searched for afresh (blob detector, robust path).
        self._prior, self._level, self._shift_px, self._growth_px = None, None, 0.0, 0.0
        self._recent.clear()
        self._rim_noise.clear()
        self._exits, self._crossings = None, []
        self._reach_px = self._present_area_px2 = 0.0

    # -- after the collapse (step 13b) ----------------------------------------------------
    def _after_collapse(self, index: int, frame: np.ndarray) -> None:
        """A frame after the collapse: ``collapsed``, unless the bubble rebounds.

        A rebound is a run of ``n_confirm`` frames whose outline is reliable and a good
        ellipse (or, clipped, the arc model stands), centred within the radius of the
        bubble before the collapse, with at least ``collapse_contrast_fraction`` of its rim
        contrast, and no size jump within the run; its frames are reported with quality
        ``rebound`` (outside the growth window). A crack network or a crumpled remnant is
        not an ellipse, and is not reported.
        """
        self.rows.append(self._row(index, None, "collapsed"))
        if self._before_collapse is None or self.end_override is not None:
            return
        blob = None
        if self._prior is None:
            # Not tracking a rebound: the blob detector alone (as in the pre-roll), and a
            # measure only of a blob where the bubble was that is not the one rejected last
            # (a remnant that stays: its blob keeps its place and, within the collapse
            # fraction, its area), so that a long tail after the collapse stays cheap.
            blob = _blob(frame, self._onset_ref, self.opts.onset_contrast,
                         onset_noise_k=self.opts.onset_noise_k)  # fmt: skip
            if blob is None or not self._rebound_blob(blob):
                self._rejected = None if blob is None else self._rejected
                self._rebound = []
                return
            m = measure_frame(frame, self.model, centre_xy_px=(blob.cx_px, blob.cy_px),
                              radius_px=blob.radius_px, options=self.opts, path="robust")  # fmt: skip
        else:
            m, _ = self._measure(frame)
        if not self._rebound_frame(m):
            self._rejected = blob
            self._rebound, self._rebounding = [], False
            self._prior, self._level, self._shift_px = None, None, 0.0
            return
        self._rebound.append((index, m))
        size = math.sqrt(m.area_px2 / math.pi)
        self._shift_px = max(size - self._size_px, 0.0) if self._prior is not None else 0.0
        self._prior = m.outline if m.outline is not None else m.shape_fit
        self._size_px, self._level = size, m.level
        if not self._rebounding and len(self._rebound) < self.opts.n_confirm:
            return
        for i, mi in self._rebound if not self._rebounding else self._rebound[-1:]:
            row = self._row(i, mi, "rebound")
            row["quality"] = "rebound"
            self.rows[i] = row
            if mi.ellipse is not None and len(mi.points_xy):
                self.outlines.append((i, (mi.points_xy + self.offset).astype(np.float32)))
        self._rebounding = True

    def _rebound_blob(self, blob: Blob) -> bool:
        """Whether a blob after the collapse is worth measuring: within the collapsed
        bubble's radius (plus its own) of its centre, and not the last rejected blob again
        (centre within that one's radius, area within ``collapse_area_fraction`` of it)."""
        cx, cy, reach, _ = self._before_collapse
        if math.hypot(blob.cx_px - cx, blob.cy_px - cy) > reach + blob.radius_px:
            return False
        old = self._rejected
        if old is None:
            return True
        f = self.opts.collapse_area_fraction
        same_place = math.hypot(blob.cx_px - old.cx_px, blob.cy_px - old.cy_px) <= old.radius_px
        return not (same_place and f * old.area_px2 <= blob.area_px2 <= old.area_px2 / f)

    def _rebound_frame(self, m: FrameMeasure | None) -> bool:
        """Whether a measure after the collapse belongs to a rebound (:meth:`_after_collapse`)."""
        if m is None or not m.ok or m.measures not in ("outline+ellipse", "ellipse", "circle"):
            return False
        cx, cy, reach, contrast = self._before_collapse
        shape = m.shape_fit or m.ellipse
        if math.hypot(shape.cx_px - cx, shape.cy_px - cy) > reach:
            return False
        if m.rim_contrast < self.opts.collapse_contrast_fraction * contrast:
            return False
        if self._rebound:
            size, last = math.sqrt(m.area_px2 / math.pi), self._size_px
            if not 0.5 * last - 3.0 <= size <= 2.0 * last + 5.0:
                return False
        return True

    # -- row collection -----------------------------------------------------------------
    # -- step 14: front light --------------------------------------------------------
    def front_light(self) -> dict:
        """The rim check's record (side JSON ``polarity.rim_check``): ``verdict``
        ``front-lit`` when most of the first ``2 n_confirm + 1`` good unclipped frames
        checked (:func:`front_light_profile`; at least one) have a ring brighter than the
        gel outside the found edge, ``as set`` when fewer, ``not checked`` without such a
        frame; ``decided`` once the verdict can no longer change."""
        verdict, decided, n_front = self._front_verdict()
        if verdict in ("off", "not checked"):
            return {"verdict": verdict, "decided": decided}
        checked = self._front
        med = {k: round(float(np.median([c[k] for _, c in checked])), 4)
               for k in ("excess", "departure", "threshold")}  # fmt: skip
        return {"verdict": verdict, "decided": decided,
                "n_checked": len(checked), "n_front": int(n_front),
                "frames": [i for i, _ in checked], **med}  # fmt: skip

    def _front_verdict(self) -> tuple[str, bool, int]:
        """(verdict, decided, frames front-lit) of :meth:`front_light`, without its medians."""
        n_max = 2 * self.opts.n_confirm + 1
        if self.opts.front_rim_reach <= 0:
            return "off", True, 0
        checked = self._front
        if not checked:
            return "not checked", False, 0
        n_front = sum(c["front"] for _, c in checked)
        verdict = "front-lit" if n_front > len(checked) / 2 else "as set"
        decided = n_front > n_max / 2 or len(checked) - n_front >= n_max / 2
        return verdict, bool(decided or len(checked) >= n_max), n_front

    def front_lit_now(self) -> bool:
        """The rim check has decided: front light (asked every frame under ``auto``: the
        counts only)."""
        verdict, decided, _ = self._front_verdict()
        return verdict == "front-lit" and decided

    def settle(self) -> None:
        """Pass on the rows and outlines no later decision can rewrite.

        Only a collapse rewrites earlier frames, from the first frame of the current run
        of unsure (or gone) frames on, and step 12b its held frames; after the collapse
        nothing changes.
        """
        if self.collapse is not None:
            # an unconfirmed rebound run may still be rewritten
            before = (
                self._rebound[0][0] if self._rebound and not self._rebounding else len(self.rows)
            )
        else:
            before = min([*self._unsure[:1], *self._gone[:1], len(self.rows)])
        if self._held:  # step 12b may rewrite them
            before = min(before, self._held[0][0])
        if self._tiny:  # ... and step 12d
            before = min(before, self._tiny[0][0])
        self.rows.settle(before)
        self.outlines.settle(before)

    def abort(self) -> None:
        """Remove the files being streamed (an error before :meth:`result`)."""
        self.rows.abort()
        self.outlines.abort()

    def _collected(self) -> tuple[pd.DataFrame | None, list]:
        """The frames table and outlines (None and [] when they went to their files)."""
        table = self.rows.finish()
        if self.outlines_npz is None:
            return table, self.outlines.as_list()
        self.outlines.write_npz(self.outlines_npz)
        return table, []

    def _retime(self, n_frames: int) -> dict:
        """``time_s`` = capture slot / fps (:func:`cavrheo.video.capture_slots`; rows are
        written with frame index / fps, rewritten only when a frame is off its index); the
        side-JSON ``clock`` record."""
        if self.clock is None:
            return {"source": "index", "reason": "no stamps given"}
        try:
            clock = self.clock.slots(n_frames)
        except (ValueError, TypeError, OverflowError, np.linalg.LinAlgError) as err:
            # stamps no one foresaw never stop the movie: the index, and why
            return {"source": "index", "reason": f"stamps unusable: {type(err).__name__}: {err}"}
        if clock.source == "pts" and clock.n_missing_slots:
            self.rows.retime("time_s", clock.slots / self.fps)
        return clock.record()

    def result(self, n_frames: int, ok: bool, reason: str) -> MovieResult:
        self._take_back(final=True)
        onset = self.onset
        if onset is None and self._candidate is not None:
            onset = self._candidate  # a bubble seen in the last frames, too few to confirm
        clock = self._retime(len(self.rows))
        table, outlines = self._collected()
        if ok and n_frames == 0:
            ok, reason = False, "no frames"
        elif ok and onset is None:
            ok, reason = False, "no bubble detected"
        rim = self.front_light()
        if rim["verdict"] == "front-lit":
            # measured all the same (no frame dropped): flagged, with the key to set
            dark = self.opts.bright_bubble is True  # the frames were inverted
            flag = (
                f"polarity: a ring {'darker' if dark else 'brighter'} than the gel outside the "
                f"found edge on {rim['n_front']} of {rim['n_checked']} frames checked (rim "
                f"{rim['excess']:+.3f} of the gel against the interior's {rim['departure']:+.3f}"
                f", noise threshold {rim['threshold']:.3f}): the edge found is the "
                f"{'dark' if dark else 'bright'} rim's inner one, R_eff reads low; "
                f"{'transmitted light' if dark else 'front light'}? set segment: bright_bubble: "
                f"{'false' if dark else 'true'} (or auto)"
            )
            reason = f"{reason}; {flag}" if reason else flag
        collapse = self.collapse if self.collapse is None or self.collapse < n_frames else None
        return MovieResult(
            frames=table,
            onset_frame=onset,
            collapse_frame=collapse,
            ok=ok,
            reason=reason,
            n_frames=n_frames,
            qc=self.qc.frames(),
            background=self.model,
            outlines=outlines,
            polarity=dict(self.polarity),
            clock=clock,
        )


# Frames decoded ahead in a background thread while the segmenter measures (FFmpeg
# decodes with the GIL released; cavrheo.video.prefetched, which segment_movie applies
# to any generator of frames it is given). Measured on the quiet 2-core machine, decoding alone / 1080p movie stage, medians of two runs of 20-30
# interleaved repetitions (benchmarks/bench_vision_prefetch.py, docs/notes/vision.md):
# H.264 0.828 / 0.887 without, 0.877 / 0.903 with; HEVC 0.887 / 0.897 without,
# 0.883 / 0.937 with. Memory: 4 frames more (8 MB at 1080p).
DECODE_PREFETCH_FRAMES = 4
# segment_movie(segmenter_nice=): measure in a thread of this much lower priority (Linux
# nice), so that the decoder's threads, the stage's critical path, take a core first and
# the measurement fills the cores they leave idle. 0 (off) until measured on a quiet
# machine: benchmarks/bench_vision_prefetch.py CLIP --variants 4,4:nice5 (notes).
SEGMENTER_NICE = 0


def _check_roi(roi_px, shape) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = (int(v) for v in roi_px)
    if not (0 <= x0 < x1 <= shape[1] and 0 <= y0 < y1 <= shape[0]):
        raise ValueError(f"roi_px {roi_px} does not fit a {shape[1]}x{shape[0]} frame")
    if min(x1 - x0, y1 - y0) < 8:
        raise ValueError(f"roi_px {roi_px} is smaller than 8x8 px")
    return x0, y0, x1, y1


def segment_movie(
    frames: Iterable[np.ndarray],
    *,
    fps: float,
    um_per_px: float,
    options: SegmentOptions | Mapping | None = None,
    onset_frame: int | None = None,
    end_frame: int | None = None,
    roi_px: tuple[int, int, int, int] | None = None,
    robust_only: bool = False,
    frames_csv: str | Path | None = None,
    outlines_npz: str | Path | None = None,
    prefetch: int = DECODE_PREFETCH_FRAMES,
    segmenter_nice: int = SEGMENTER_NICE,
    clock=None,
    reopen=None,
    **option_overrides,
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
        Capture frame rate, frames/s (time = capture slot / fps; the slot is the frame
        index unless ``clock`` places the frames otherwise).
    um_per_px : float
        Image scale, micrometres per pixel.
    options : SegmentOptions or mapping, optional
        Thresholds (config.yaml ``segment:``); ``option_overrides`` replace single ones
        (e.g. ``n_confirm=2``).
    onset_frame : int, optional
        Per-sample override: the bubble's first frame (the frames before it are the
        background, none is searched for a bubble).
    end_frame : int, optional
        Per-sample override: the first frame after the growth window (the collapse);
        automatic collapse detection is off, nothing is measured from it on.
    roi_px : (x0, y0, x1, y1), optional
        Per-sample override: only columns x0..x1-1 and rows y0..y1-1 are analysed (the
        ROI border acts as the frame border); coordinates stay full-frame.
    robust_only : bool
        Measure every frame on the robust path (for benchmarks of the switching rule).
    frames_csv, outlines_npz : path, optional
        Stream the frames table (the bytes :func:`cavrheo.io.write_csv` writes) and the
        outlines (:func:`write_outlines`) to these files as the movie is read, so memory
        stays flat however long the movie; both appear (atomically) only when the movie
        ends. ``MovieResult.frames`` is then None and ``MovieResult.outlines`` empty.
    prefetch : int
        A generator (e.g. :func:`cavrheo.video.iter_frames`) is run in a background
        thread up to this many frames ahead (:func:`cavrheo.video.prefetched`), so that
        decoding overlaps the measurement; 0, a sequence's iterator, or an iterable that
        already decodes ahead: consumed in the calling thread.
    segmenter_nice : int
        > 0: the frames are measured in a thread of this much lower scheduling priority
        (Linux nice; the caller waits), while decoding keeps the caller's; elsewhere the
        same priority.
    clock : cavrheo.video.FrameClock, optional
        The stamps of ``frames`` (``iter_frames(..., clock=)``): ``time_s`` = capture slot
        / fps (:func:`cavrheo.video.capture_slots`), so that dropped frames leave their
        time empty; without it, or with stamps that cannot be trusted, slot = frame index.
        ``MovieResult.clock`` records which.
    reopen : callable, optional
        ``reopen()`` -> (frames, clock): the same movie from its first frame again. With
        ``bright_bubble: auto`` a movie the probe decides dark field is segmented again
        inverted from its first frame (its frames those of ``true``), and one whose rim
        check (step 14, :func:`front_light_profile`) finds the edge a rim's inner one
        again with the other polarity (at most three passes; ``polarity.restarted`` says
        why). A sequence of frames (list, tuple, array) is its own; without either, the
        probe's decision is taken mid-movie as before and a front-lit verdict flagged.

    Returns
    -------
    MovieResult
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive finite number, got {fps!r}")
    if not (np.isfinite(um_per_px) and um_per_px > 0):
        raise ValueError(f"um_per_px must be a positive finite number, got {um_per_px!r}")
    if isinstance(options, SegmentOptions):
        opts = SegmentOptions.from_mapping(
            {f.name: getattr(options, f.name) for f in fields(options)}, **option_overrides
        )
    else:
        opts = SegmentOptions.from_mapping(options, **option_overrides)
    if onset_frame is not None and onset_frame < 1:
        raise ValueError(f"onset_frame must be >= 1 (frame 0 is background), got {onset_frame}")
    if end_frame is not None and onset_frame is not None and end_frame <= onset_frame:
        raise ValueError(f"end_frame {end_frame} must be after onset_frame {onset_frame}")
    if reopen is None and isinstance(frames, list | tuple | np.ndarray):
        reopen = lambda: (frames, clock)  # noqa: E731  (a sequence is read again)
    restart = opts.bright_bubble == "auto" and reopen is not None
    run = functools.partial(_segment_pass, fps=fps, um_per_px=um_per_px,
                            onset_frame=onset_frame, end_frame=end_frame, roi_px=roi_px,
                            robust_only=robust_only, frames_csv=frames_csv,
                            outlines_npz=outlines_npz, prefetch=prefetch,
                            segmenter_nice=segmenter_nice)  # fmt: skip
    first = run(frames, opts, clock=clock, restartable=restart)
    if not isinstance(first, _MovieTracker):
        return first
    # auto, again from the first frame with the other polarity: the probe decided dark
    # field (inverted, as with true), or the rim check found the edge a rim's inner one
    # (step 14). A movie decided dark field whose rim check then finds the same once more
    # is segmented a third time as read.
    evidence = first.polarity.get("evidence", {})
    records, stopped = [], first
    for _ in range(2):
        pol = stopped.polarity
        if pol["stop"] == "bright":
            invert = True
            records.append(f"decided dark field on frames {evidence.get('frames')}: "
                           "segmented again inverted from the first frame (as with true)")  # fmt: skip
        else:
            rim = stopped.front_light()
            invert = not pol["inverted"]
            records.append(
                f"segmented {'inverted' if pol['inverted'] else 'as read'}: a ring "
                f"{'darker' if pol['inverted'] else 'brighter'} than the gel outside the found "
                f"edge on {rim['n_front']} of {rim['n_checked']} frames (frames {rim['frames']}): "
                f"again {'inverted' if invert else 'as read'} (as with {str(invert).lower()})"
            )  # fmt: skip
        frames, clock = reopen()
        stopped = run(frames, replace(opts, bright_bubble=invert), clock=clock,
                      restartable=pol["stop"] == "bright")  # fmt: skip
        if not isinstance(stopped, _MovieTracker):
            break
    result = stopped
    polarity = {"bright_bubble": "auto", "inverted": invert, "evidence": evidence,
                "rim_check": result.polarity.get("rim_check", {}),
                "restarted": "; ".join(records)}  # fmt: skip
    if first.polarity["stop"] == "front":
        polarity["rim_check_first"] = first.front_light()
    return replace(result, polarity=polarity)


def _segment_pass(frames, opts, *, fps, um_per_px, onset_frame, end_frame, roi_px, robust_only,
                  frames_csv, outlines_npz, prefetch, segmenter_nice, clock,
                  restartable: bool = False):  # fmt: skip
    """One pass of :func:`segment_movie` over ``frames``: its result, or, with
    ``restartable``, the tracker stopped where :func:`_segment_frames` stops (its streamed
    files removed)."""
    tracker = _MovieTracker(opts, fps=fps, mm_per_px=m_to_mm(um_to_m(um_per_px)),
                            offset_xy=(0, 0) if roi_px is None else (int(roi_px[0]), int(roi_px[1])),
                            onset_frame=onset_frame, end_frame=end_frame,
                            robust_only=robust_only, frames_csv=frames_csv,
                            outlines_npz=outlines_npz, clock=clock)  # fmt: skip
    # OpenCV's own threads cannot speed up calls on a few thousand ray samples, and their
    # pool busy-waits after each call on the core the video decoder's threads need.
    cv_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    iterator = iter(frames)
    if prefetch > 0 and inspect.isgenerator(iterator) and not is_prefetched(iterator):
        iterator = prefetched(iterator, prefetch)
    try:
        if segmenter_nice > 0:
            result = _in_lower_priority_thread(
                lambda: _segment_frames(iterator, tracker, roi_px, restartable), segmenter_nice
            )
        else:
            result = _segment_frames(iterator, tracker, roi_px, restartable)
        if result is None:
            tracker.abort()
            return tracker
        return result
    except BaseException:
        tracker.abort()
        raise
    finally:
        if iterator is not frames and hasattr(iterator, "close"):
            iterator.close()  # stops a decoding thread left before the movie's end
        cv2.setNumThreads(cv_threads)


def _in_lower_priority_thread(run, nice: int):
    """``run()`` in a new thread whose nice value is raised by ``nice`` (Linux: per
    thread; elsewhere unchanged); its result or its exception."""
    out: dict = {}

    def work() -> None:
        try:
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + nice)
        except (AttributeError, OSError):
            pass  # no per-thread priority here: the same priority
        try:
            out["value"] = run()
        except BaseException as err:  # raised in the caller
            out["error"] = err

    thread = threading.Thread(target=work, name="cavrheo-segment", daemon=True)
    thread.start()
    thread.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def _inverted(frame: np.ndarray) -> np.ndarray:
    """A dark-field frame as a bright-field one (``bright_bubble``): integer frames
    mirrored in their type's range, float frames in 0..255."""
    if np.issubdtype(frame.dtype, np.integer):
        return np.iinfo(frame.dtype).max - frame
    return np.float32(255.0) - frame.astype(np.float32, copy=False)


def _inversion_top(frame: np.ndarray) -> float:
    """The value :func:`_inverted` mirrors ``frame`` in."""
    return float(np.iinfo(frame.dtype).max) if np.issubdtype(frame.dtype, np.integer) else 255.0


class _PolarityProbe:
    """Step 0 (``bright_bubble: auto``): is the bubble darker than the gel (transmitted
    light) or brighter (dark field)? Decided only on a departure from the pre-roll that
    grows like a bubble; otherwise undecided, taken as transmitted light (``false``).

    On the onset detector's grid (:func:`onset_step`) the background is the running mean
    of the pre-roll (as the tracker's: until ``n_background`` frames or the first
    departure; needle and unlit samples left out), and the pre-roll's **temporal noise**
    the pooled per-sample sd of its 3x3 means (each frame divided by its median; the
    median of the per-sample variances, unbiased by the chi-square median), at least the
    **quantisation floor**: one grey level over the sample's background (a movie whose
    codec left no noise changes by whole levels). A later frame's ratio to the background
    (divided by its median: flash frames, exposure pumping and drift; a 3x3 mean) departs
    where ``|ratio - 1|`` exceeds ``max(onset_contrast, onset_noise_k x`` that noise).
    The departing regions of each sign are candidates when they are:

    - at least the onset detector's size (4 px) and not touching the frame's edge;
    - compact: holes filled (a dark rim's bright centre), at least ``polarity_min_fill``
      of the bounding box, which is at most ``polarity_max_aspect`` long / wide;
    - of one contrast sign: that sign carries most of the departing contrast within 1.5
      radii of the region's centre (a dark rim's bright centre or a halo is the minority);
    - a step, not a gradient: the mean |change| in it at least twice the threshold (a
      step of contrast c is cut at its half level by a threshold c / 2).

    Whether it lies at the needle's tip (within its radius + 2 samples of the needle
    sample farthest from where the bar enters) is recorded, not required: on dark-field
    frames the needle is often bright and the dark bar found is a patch of the gel
    (redteam3's movies inverted: 7 of 9 missed when it was required).

    The candidate of the largest |change| x area is followed from frame to frame (same
    sign, centres within the sum of the radii). A bubble is decided when the last
    ``n_confirm`` frames of the run grew: the filled area strictly increasing frame to
    frame, the equivalent radius larger by at least one grid sample, and the area by
    a larger factor than the region's peak change (a bump of light whose amplitude grows
    grows its region by less than its peak: a dome, a cone or a Gaussian whose mean
    change is twice the threshold; a bubble's peak is its rim's). Dust that drifts, a
    lens spot, codec blocks and an illumination change do not grow so. The
    frames of a run are held by :func:`_segment_frames` (at most ``n_confirm``) and fed
    to the tracker once decided, inverted if bright: the tracker sees the frames it would
    see with the option set. Once the tracker has found a (dark) bubble in the frames
    fed to it the probe stops: it keeps it."""

    def __init__(self, opts: SegmentOptions) -> None:
        self.opts = opts
        self._sum: np.ndarray | None = None  # pre-roll grids (the background)
        self._sum_n: np.ndarray | None = None  # their 3x3 means / median, and squares
        self._sq_n: np.ndarray | None = None
        self._n = 0
        self._ref: _OnsetReference | None = None
        self._thr: np.ndarray | None = None
        self._level = 1.0  # one grey level of the frames
        self._step = 1  # the grid's subsampling
        self.noise = math.nan  # pooled temporal noise of the pre-roll (fraction)
        self.floor = math.nan  # its quantisation floor (median over the samples)
        self.tip: tuple[float, float] | None = None  # needle tip on the grid (row, col)
        self.run: list[dict] = []  # the current run (frame, sign, area, r, x, y px)
        self.bright: bool | None = None  # the decision; None: not yet
        self.z = math.nan  # the decided region's mean change / noise x sqrt(samples / 9)
        self.stopped = ""  # why the probe stopped undecided (the tracker's onset)
        self.rejected = dict.fromkeys(("edge", "shape", "sign", "gradient"), 0)
        self.lapses = {"no_growth": 0, "lost": 0}  # windows that did not grow, runs lost
        self._exclude = _NeedleMaskCache(opts.needle_contrast)

    def offer(self, index: int, frame: np.ndarray) -> str:
        """``none`` (no candidate), ``departure`` (a run goes on: hold the frame),
        ``lapsed`` (the run ended without a decision: release the held frames; a new run
        may start with this frame) or ``decided`` (:attr:`bright` set)."""
        self._step = step = onset_step(frame.shape)
        grid = frame[::step, ::step].astype(np.float32)
        if self._sum is None and not np.issubdtype(frame.dtype, np.integer):
            steps = np.diff(np.unique(grid))  # float frames: their smallest level step
            self._level = float(steps[steps > 0].min()) if (steps > 0).any() else 1.0
        frozen = self._n >= self.opts.n_background or bool(self.run)
        departs, here = False, None
        if self._n >= 2 or frozen:  # the running mean of the pre-roll, as the tracker's
            if self._ref is None or not frozen:
                self._reference(frame)
            departs, here = self._candidate(grid, step)
        if not departs and not frozen:
            self._accumulate(grid)
        if here is None or (self.run and not self._same_place(here)):
            lapsed = bool(self.run)
            if lapsed:
                self.lapses["lost"] += 1
            self.run = [] if here is None else [dict(frame=index, **here)]
            return "lapsed" if lapsed else ("departure" if here is not None else "none")
        self.run.append(dict(frame=index, **here))
        n = self.opts.n_confirm
        if len(self.run) < n:
            return "departure"
        last = self.run[-n:]
        areas = [r["area"] for r in last]
        grew = (
            all(b > a for a, b in zip(areas, areas[1:], strict=False))
            and math.sqrt(areas[-1] / math.pi) - math.sqrt(areas[0] / math.pi) >= 1.0
            # the area, not only the contrast: a bump of light whose amplitude grows
            # grows its region by less than its peak (a dome, a cone, a Gaussian once
            # its mean is twice the threshold); a bubble's peak is its rim's
            and areas[-1] / areas[0] > last[-1]["peak"] / last[0]["peak"]
        )
        if not grew:
            self.lapses["no_growth"] += 1
            if len(self.run) > n:  # the oldest frame leaves the window (released)
                self.run = self.run[1:]
            return "departure"
        self.run = last
        self.bright, self.z = bool(last[-1]["sign"] > 0), float(last[-1]["z"])
        return "decided"

    def stop(self, reason: str) -> None:
        self.stopped = reason

    def _accumulate(self, grid: np.ndarray) -> None:
        g = cv2.blur(grid, (3, 3))
        g = (g / np.float32(max(_np_median(g[::4, ::4]), 1e-6))).astype(np.float64)
        if self._sum is None:
            self._sum, self._sum_n, self._sq_n = grid.copy(), g, g * g
        else:
            self._sum += grid
            self._sum_n += g
            self._sq_n += g * g
        self._n += 1

    def _reference(self, frame: np.ndarray) -> None:
        """Background, threshold map, noise and needle tip from the pre-roll so far."""
        bg = self._sum / np.float32(self._n)
        mask = self._exclude(bg)
        self._ref = ref = _onset_reference(bg, self.opts.min_light_fraction, mask)
        n = self._n
        mean = self._sum_n / n
        var = np.maximum(self._sq_n / n - mean * mean, 0.0) * (n / max(n - 1, 1))
        var = var / np.maximum(mean * mean, 1e-12)
        use = ~ref.fill
        nu = max(n - 1, 1)
        chi_median = (1.0 - 2.0 / (9.0 * nu)) ** 3  # median of chi2_nu / nu
        self.noise = math.sqrt(_np_median(var[use]) / chi_median) if use.any() else 0.0
        floor = np.float32(self._level) / ref.divisor
        self.floor = float(_np_median(floor[use])) if use.any() else 0.0
        self._thr = np.maximum(np.float32(self.opts.onset_contrast),
                               np.float32(self.opts.onset_noise_k)
                               * np.maximum(np.float32(self.noise), floor))  # fmt: skip
        self.tip = _needle_tip(mask)

    def _candidate(self, grid: np.ndarray, step: int) -> tuple[bool, dict | None]:
        """(any departing region of the onset detector's size, the best candidate)."""
        ref, opts = self._ref, self.opts
        ratio = grid / ref.divisor
        gain = _np_median(ratio[::4, ::4])
        if not gain > 0:
            return False, None
        ratio = ratio / np.float32(gain) - np.float32(1.0)
        ratio[ref.fill] = 0.0
        d = cv2.blur(ratio, (3, 3))
        thr = self._thr
        hgt, wid = d.shape
        departs, best = False, None
        for sign in (1.0, -1.0):
            mask = (d > thr) if sign > 0 else (d < -thr)
            if not mask.any():
                continue
            n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                                   connectivity=8)  # fmt: skip
            for i in range(1, n):
                x0, y0, w, h, area = (int(v) for v in stats[i])
                radius = 0.25 * (w + h) * step
                if radius < 4.0:  # the onset detector's smallest blob
                    continue
                departs = True
                if x0 == 0 or y0 == 0 or x0 + w >= wid or y0 + h >= hgt:
                    self.rejected["edge"] += 1
                    continue
                sub = labels[y0 : y0 + h, x0 : x0 + w] == i
                # holes filled with the needle's samples as a wall: a rim the needle cuts
                # (a front-lit or dark-field ring crossed by the bar) still closes
                filled = _filled_area(sub, ref.fill[y0 : y0 + h, x0 : x0 + w])
                if filled < opts.polarity_min_fill * w * h or max(w, h) > (
                    opts.polarity_max_aspect * min(w, h)
                ):
                    self.rejected["shape"] += 1
                    continue
                r_s = 0.25 * (w + h)  # radius in grid samples
                cy, cx = y0 + (h - 1) / 2, x0 + (w - 1) / 2
                at_tip = None  # recorded, not required (a dark-field frame's "needle"
                if self.tip is not None:  # is often a dark patch: a bright needle)
                    ys, xs = np.nonzero(sub)
                    near = np.min(np.hypot(ys + y0 - self.tip[0], xs + x0 - self.tip[1]))
                    at_tip = bool(near <= r_s + 2.0)
                vals = d[y0 : y0 + h, x0 : x0 + w][sub]
                change, peak = float(np.mean(vals)), float(np.max(np.abs(vals)))
                if abs(change) < 2.0 * float(np.mean(thr[y0 : y0 + h, x0 : x0 + w][sub])):
                    self.rejected["gradient"] += 1
                    continue
                if not self._one_sign(d, thr, cx, cy, r_s, sign):
                    self.rejected["sign"] += 1
                    continue
                mass = abs(change) * area
                if best is None or mass > best["mass"]:
                    noise = max(self.noise, self.floor, 1e-6)
                    best = dict(sign=sign, area=filled, mass=mass, change=change, peak=peak,
                                at_tip=at_tip,
                                z=change * math.sqrt(area / 9.0) / noise,
                                x_px=float(cx * step), y_px=float(cy * step),
                                r_px=float(r_s * step))  # fmt: skip
        if best is not None:
            best.pop("mass")
        return departs, best

    @staticmethod
    def _one_sign(d, thr, cx, cy, r_s, sign) -> bool:
        """Most of the departing contrast within 1.5 radii of the centre has this sign."""
        hgt, wid = d.shape
        reach = 1.5 * r_s + 1.0
        y0, y1 = max(int(cy - reach), 0), min(int(cy + reach) + 2, hgt)
        x0, x1 = max(int(cx - reach), 0), min(int(cx + reach) + 2, wid)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        disc = np.hypot(yy - cy, xx - cx) <= reach
        win, t = d[y0:y1, x0:x1], thr[y0:y1, x0:x1]
        pos = float(np.sum(win[disc & (win > t)]))
        neg = -float(np.sum(win[disc & (win < -t)]))
        return (pos > neg) if sign > 0 else (neg > pos)

    def _same_place(self, here: dict) -> bool:
        last = self.run[-1]
        d = math.hypot(here["x_px"] - last["x_px"], here["y_px"] - last["y_px"])
        return here["sign"] == last["sign"] and d <= here["r_px"] + last["r_px"]

    def evidence(self) -> dict:
        """What the side JSON records of the decision."""
        measured = {
            "noise": round(self.noise, 5) if math.isfinite(self.noise) else None,
            "floor": round(self.floor, 5) if math.isfinite(self.floor) else None,
            "needle_tip_px": None if self.tip is None else [
                round(self.tip[1] * self._step, 1), round(self.tip[0] * self._step, 1)],
            "rejected": dict(self.rejected), "lapsed": dict(self.lapses),
        }  # fmt: skip
        if self.bright is None:
            why = self.stopped or (
                f"no compact region of one contrast sign grew over "
                f"{self.opts.n_confirm} consecutive frames"
            )
            return {"decided": False, "reason": f"{why}: transmitted light assumed",
                    **measured}  # fmt: skip
        return {
            "decided": True, "bright": self.bright, "z": round(self.z, 2),
            "frames": [r["frame"] for r in self.run],
            "area_px2": [round(r["area"] * self._step**2, 1) for r in self.run],
            "change": [round(r["change"], 4) for r in self.run],
            "centre_px": [round(self.run[-1]["x_px"], 1), round(self.run[-1]["y_px"], 1)],
            "at_needle_tip": self.run[-1]["at_tip"],
            **measured,
        }  # fmt: skip


def _filled_area(sub: np.ndarray, wall: np.ndarray | None = None) -> int:
    """Samples of a region with its holes filled (the background reached from the border
    4-connected, so an 8-connected rim stays closed). ``wall`` (the needle's and unlit
    samples, which never depart) closes the region where it cuts it; the wall's own
    samples are not counted."""
    if wall is None or not wall.any():
        return int(np.count_nonzero(ndimage.binary_fill_holes(sub)))
    return int(np.count_nonzero(ndimage.binary_fill_holes(sub | wall) & ~(wall & ~sub)))


def _needle_tip(mask: np.ndarray) -> tuple[float, float] | None:
    """(row, col) of the needle's tip on a grid: the mask sample farthest from the
    centroid of the samples where it enters the frame; None without a needle: no mask,
    one that does not enter from an edge, or one no longer than twice its mean width
    (area / length: a dark patch at the edge, not a bar)."""
    if not mask.any():
        return None
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    edge = (ys == 0) | (xs == 0) | (ys == h - 1) | (xs == w - 1)
    if not edge.any():
        return None
    ey, ex = ys[edge].mean(), xs[edge].mean()
    reach = np.hypot(ys - ey, xs - ex)
    k = int(np.argmax(reach))
    length = float(reach[k]) + 1.0
    if length < 2.0 * ys.size / length:
        return None
    return float(ys[k]), float(xs[k])


def _segment_frames(iterator, tracker: _MovieTracker, roi_px,
                    restartable: bool = False) -> MovieResult | None:  # fmt: skip
    """Feed the frames to the tracker (checking sizes and the ROI); its result. With
    ``restartable`` None instead, ``tracker.polarity["stop"]`` saying why, as soon as the
    movie is known to need the other polarity from its first frame: ``bright`` when the
    probe decides dark field (the caller segments it again inverted, as with ``true``),
    ``front`` when the rim check (step 14) finds the edge a rim's inner one."""
    roi = None
    ok, reason, shape, index = True, "", None, -1
    setting = tracker.opts.bright_bubble
    invert = setting is True
    probe = _PolarityProbe(tracker.opts) if setting == "auto" else None
    probe_done, held = None, []
    while True:
        if restartable and tracker.front_lit_now():
            tracker.polarity = {"bright_bubble": setting, "inverted": bool(invert),
                                "stop": "front"}  # fmt: skip
            if setting == "auto":
                tracker.polarity["evidence"] = (probe_done or probe).evidence()
            return None
        try:
            frame = next(iterator)
        except StopIteration:
            break
        except MovieError as err:
            ok, reason = False, str(err)
            break
        frame = np.asarray(frame)
        if frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        if shape is None:
            shape = frame.shape
            if roi_px is not None:
                try:
                    roi = _check_roi(roi_px, shape)
                except ValueError as err:
                    ok, reason = False, str(err)
                    break
        elif frame.shape != shape:
            ok, reason = False, f"frame {index + 1}: size {frame.shape} != first frame {shape}"
            break
        index += 1
        if roi is not None:
            frame = frame[roi[1] : roi[3], roi[0] : roi[2]]
        if probe is not None:
            held.append((index, frame))
            state = probe.offer(index, frame)
            if state != "decided":
                # the frames of the run are held (at most n_confirm), the others fed
                extra = len(held) - len(probe.run)
                if extra > 0:
                    _feed(tracker, held[:extra], invert)
                    held = held[extra:]
                if not probe.run and tracker.onset is not None:  # the tracker keeps it
                    probe.stop(f"the tracker found a dark bubble (onset frame {tracker.onset}) "
                               "before a growing region decided")  # fmt: skip
                    probe_done, probe = probe, None
                continue
            # decided (a tracker already following a dark bubble keeps it)
            invert = probe.bright and tracker.onset is None and tracker._candidate is None
            if probe.bright and tracker.onset is None and restartable:
                # again from the first frame, inverted (also when the tracker holds an
                # unconfirmed dark candidate, e.g. a dark-field bubble's dark centre: a
                # transmitted movie so decided wrongly is caught by the rim check)
                tracker.polarity = {"bright_bubble": setting, "inverted": False,
                                    "stop": "bright", "evidence": probe.evidence()}  # fmt: skip
                return None
            if invert:
                tracker.invert_background(_inversion_top(frame),
                                          np.issubdtype(frame.dtype, np.integer))  # fmt: skip
                # the inverted grey levels' transfer curve from here on (_transfer_of)
                tracker.opts = replace(tracker.opts, bright_bubble=True)
            probe_done, probe = probe, None
            _feed(tracker, held, invert)
            held = []
            continue
        _feed(tracker, [(index, frame)], invert)
    _feed(tracker, held, invert)  # a run the movie's end cut short: undecided
    tracker.polarity = {"bright_bubble": setting, "inverted": bool(invert)}
    if setting == "auto":
        tracker.polarity["evidence"] = (probe_done or probe).evidence()
    if restartable and tracker.front_light()["verdict"] == "front-lit":
        tracker.polarity["stop"] = "front"
        return None
    tracker.polarity["rim_check"] = tracker.front_light()
    return tracker.result(index + 1, ok, reason)


def _feed(tracker: _MovieTracker, frames: list, invert: bool) -> None:
    for index, frame in frames:
        tracker.feed(index, _inverted(frame) if invert else frame)
        tracker.settle()


def write_outlines(path: str | Path, outlines: list[tuple[int, np.ndarray]]) -> None:
    """Write :attr:`MovieResult.outlines` atomically as a compressed ``.npz``.

    Arrays: ``frame_index`` int64 (n,), ``offsets`` int64 (n + 1,), ``x_px`` and ``y_px``
    float32 (M,): frame k's points are ``x_px[offsets[k]:offsets[k + 1]]`` (x = column,
    y = row, full-frame px). An empty list writes n = 0 arrays.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = np.array([len(p) for _, p in outlines], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    pts = (
        np.concatenate([p for _, p in outlines]).astype(np.float32)
        if outlines
        else np.zeros((0, 2), np.float32)
    )
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez_compressed(
                handle,
                frame_index=np.array([i for i, _ in outlines], dtype=np.int64),
                offsets=offsets,
                x_px=np.ascontiguousarray(pts[:, 0]),
                y_px=np.ascontiguousarray(pts[:, 1]),
            )
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


class _QCKeeper:
    """Keeps the first frame of the bubble, frames at ages 2^k, and the latest good frame.

    Holds references (no copies); at most ``n_max + 1`` frames at any time.
    """

    def __init__(self, n_max: int, offset_xy: tuple[int, int] = (0, 0)) -> None:
        self.n_max = n_max
        self.offset_xy = (int(offset_xy[0]), int(offset_xy[1]))
        self.fixed: dict[int, QCFrame] = {}
        self.latest: QCFrame | None = None

    def clear(self) -> None:
        self.fixed, self.latest = {}, None

    def offer(self, index, start, frame, row, m, model) -> None:
        if self.n_max == 0:
            return
        entry = QCFrame(index, frame, dict(row), model.needle_mask, m.points_xy, self.offset_xy)
        age = index - start
        if age == 0 or (age & (age - 1)) == 0:
            self.fixed[index] = entry
            powers = sorted(k for k in self.fixed if k != start)
            while len(self.fixed) > max(self.n_max - 1, 1):
                del self.fixed[powers.pop(0)]
        self.latest = entry

    def drop_from(self, index: int) -> None:
        """Forget frames from ``index`` on (after a collapse decided late)."""
        self.fixed = {k: v for k, v in self.fixed.items() if k < index}
        if self.latest is not None and self.latest.frame_index >= index:
            self.latest = max(self.fixed.values(), key=lambda q: q.frame_index, default=None)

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
    offset_xy: tuple[float, float] = (0, 0),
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
        Edge points in ``image`` coordinates, drawn as yellow dots.
    offset_xy : (x, y), optional
        Full-frame px of ``image``'s top-left pixel (:attr:`QCFrame.offset_xy`, the
        ``roi_px`` origin of a cropped frame); the row's full-frame centroid is shifted
        by it.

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
    px_per_mm = 1.0 / m_to_mm(um_to_m(um_per_px))
    major = row.get("major_mm", math.nan)
    if row.get("detected", 0) and np.isfinite(major):
        centre = (row["centroid_x_mm"] * px_per_mm - offset_xy[0],
                  row["centroid_y_mm"] * px_per_mm - offset_xy[1])  # fmt: skip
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


def _transfer_record(setting, setting_source: str, info) -> dict:
    """The side-JSON record of the transfer curve a movie is measured with: the setting
    (``auto`` or a curve) and where it came from, the container's tag, the curve used and
    its source (``tag``, ``config``, ``sample sheet`` or ``default (untagged)``)."""
    from cavrheo.transfer import UNTAGGED, container_note, resolve_transfer

    # A folder of frames carries no curve: scientific cameras write raw (linear) frames.
    folder = info.codec == "frames"
    used, source = resolve_transfer(setting, info.transfer, info.code_range,
                                    untagged="linear" if folder else UNTAGGED)  # fmt: skip
    if source == "default (untagged)" and folder:
        source = "default (frames folder: linear)"
    declared = info.transfer or container_note(info.color_trc)
    if not info.transfer and declared:
        declared += ": not modelled"
    return {"setting": str(setting), "declared": declared or "untagged",
            "color_trc": info.color_trc, "code_range": info.code_range, "used": used,
            "source": setting_source if source == "setting" else source}  # fmt: skip


def segment_sample(
    movie: str,
    *,
    fps: float,
    um_per_px: float,
    options: Mapping | None,
    overrides: Mapping,
    frames_csv: str | Path,
    outlines_npz: str | Path,
    qc_dir: str | Path,
    log=None,
) -> dict:
    """Segment one sample's movie into its files; return the side-file record (``meta``).

    Writes the frames table and outlines (streamed, atomic), the QC frames under
    ``qc_dir``, and returns ``movie, fps, um_per_px, status, reason, overrides`` plus the
    probe's and the segmenter's facts, and ``rolling_shutter`` (the readout estimated and,
    when distinguishable from zero or given, removed: :mod:`cavrheo.rolling_shutter`). A
    movie that cannot be read fails the sample with a reason naming the file; a decode
    failure mid-movie keeps the rows read before it.
    """
    from cavrheo import rolling_shutter
    from cavrheo.io import write_csv, write_png
    from cavrheo.video import FrameClock, iter_frames, probe

    options, movie_overrides, shutter = rolling_shutter.split_options(options, overrides)
    setting, setting_source = options.get("transfer", "auto"), "config"
    if "transfer" in movie_overrides:
        setting, setting_source = movie_overrides.pop("transfer"), "sample sheet"
    qc_dir = Path(qc_dir)
    qc_dir.mkdir(parents=True, exist_ok=True)
    meta = {"movie": movie, "fps": fps, "um_per_px": um_per_px, "status": "ok", "reason": ""}
    meta["overrides"] = dict(overrides)
    result = None
    try:
        info = probe(movie, fps=fps)
        meta.update(width_px=info.width, height_px=info.height, codec=info.codec,
                    n_frames_reported=info.n_frames_reported, fps_container=info.fps_container,
                    rotation_deg=info.rotation_deg)  # fmt: skip
        meta["transfer"] = _transfer_record(setting, setting_source, info)
        options = {**options, "transfer": meta["transfer"]["used"]}

        def reopen():
            clock = FrameClock()
            return iter_frames(movie, prefetch=DECODE_PREFETCH_FRAMES, clock=clock), clock

        frames, clock = reopen()
        result = segment_movie(frames, fps=fps, um_per_px=um_per_px,
                               options=options, **movie_overrides, frames_csv=frames_csv,
                               outlines_npz=outlines_npz, clock=clock, reopen=reopen)  # fmt: skip
    except (MovieError, OSError, ValueError) as err:
        if log is not None:
            log.error("cannot read %s: %s", movie, err)
        reason = str(err) if movie in str(err) else f"movie {movie}: {err}"
        meta.update(status="failed", reason=reason, n_frames=0)
    if result is None:
        write_csv(frames_csv, pd.DataFrame(columns=list(FRAME_COLUMNS)))
        write_outlines(outlines_npz, [])
        return meta
    meta.update(n_frames=result.n_frames, onset_frame=result.onset_frame,
                collapse_frame=result.collapse_frame, segment_reason=result.reason)  # fmt: skip
    meta["polarity"] = result.polarity  # bright_bubble as set, as used, and why (auto)
    meta["clock"] = result.clock  # time_s from the stamps (pts) or the frame index
    if not result.ok:
        reason = result.reason if movie in result.reason else f"movie {movie}: {result.reason}"
        meta.update(status="failed", reason=reason)
    elif result.reason:
        meta.update(status="flagged", reason=f"movie {movie}: {result.reason}")
    if result.ok:  # the readout estimated and removed (cavrheo.rolling_shutter)
        meta["rolling_shutter"] = rolling_shutter.correct_sample(
            frames_csv, outlines_npz, fps=fps, um_per_px=um_per_px, width_px=info.width,
            height_px=info.height, rotation_deg=info.rotation_deg, onset_frame=result.onset_frame,
            collapse_frame=result.collapse_frame, setting=shutter)  # fmt: skip
    for qc in result.qc:
        drawn = draw_qc(qc.image, qc.row, needle_mask=qc.needle_mask, um_per_px=um_per_px,
                        points_xy=qc.points_xy, offset_xy=qc.offset_xy)  # fmt: skip
        write_png(qc_dir / f"frame_{qc.frame_index:05d}.png", drawn[:, :, ::-1])
    return meta
