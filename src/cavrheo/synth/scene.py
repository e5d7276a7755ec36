"""Render one synthetic transmitted-light frame of a bubble inflating in a gel.

The scene is what a phone camera sees looking down through a gel block lit from below:

- a background of level ``background_level`` (grey levels) with radial vignetting and a
  slow illumination drift (a function of the movie time passed in);
- the bubble as a diverging air lens: a thick dark rim just inside the outline and a
  brighter centre, with a smooth transition between them;
- a dark needle bar from one image edge to its tip (at the bubble centre), present with
  or without a bubble;
- a Gaussian point-spread function (PSF), motion blur (the lens averaged over
  sub-exposure states) and sensor noise (shot + read noise).

Conventions
-----------
- Pixel coordinates: x to the right (column), y down (row); pixel centres sit at integer
  coordinates, so pixel ``[row, col]`` is the point ``(x=col, y=row)``.
- An ellipse is ``EllipseState(cx_px, cy_px, a_px, b_px, angle_deg)`` with semi-axes
  ``a_px >= b_px`` and the major axis at ``angle_deg`` from +x towards +y (clockwise on
  screen, since y points down).
- The outline is exact: the lens transmission is a function of the signed distance ``d``
  to the ellipse (first-order distance ``G / |grad G|`` of ``G = rho - 1``, with
  ``rho = sqrt((u/a)^2 + (v/b)^2)`` in the ellipse frame, exact on the outline), and the
  step from rim to background is convolved with the PSF analytically,
  ``I = B [1 - (1 - T_rim) Phi(-d / sigma)]`` (``Phi``, the normal CDF, through a tanh
  approximation good to 2e-4 and odd about 0, 25x faster than erf). At ``d = 0`` this is
  exactly ``B (1 + T_rim) / 2``: the level halfway between rim and background sits on the
  true ellipse (up to the curvature bias of a Gaussian blur, ``sigma^2 / (2 R)`` or 0.02 px for
  a 12 px bubble at sigma = 0.7 px, which this model does not add).
- Motion blur: the lens transmission is averaged with equal weights over ``ellipse`` and
  ``blur_states``. The frame time is the exposure mid-point, so ``ellipse`` is the truth
  and ``blur_states`` should be placed symmetrically in time around it. Blur states that
  are scaled copies of ``ellipse`` about its centre (same centre, angle and aspect ratio)
  take a fast path that reuses its geometry; others are evaluated in full.
- Noise: ``rng=None`` renders a noise-free frame (for tests of the geometry); pass a
  ``np.random.default_rng(seed)`` for sensor noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import ellipe, erf, ndtri

__all__ = [
    "EllipseState",
    "SceneStyle",
    "ellipse_area_perimeter",
    "ellipse_bbox_half_extent_px",
    "render_frame",
]

_NEEDLE_EDGES = ("top", "bottom", "left", "right")


@dataclass(frozen=True)
class EllipseState:
    """One drawn ellipse, in pixels.

    Parameters
    ----------
    cx_px, cy_px : float
        Centre (x right, y down; pixel centres at integer coordinates), px.
    a_px, b_px : float
        Semi-major and semi-minor axes, px, ``a_px >= b_px > 0``.
    angle_deg : float
        Angle of the major axis from +x towards +y, degrees.
    """

    cx_px: float
    cy_px: float
    a_px: float
    b_px: float
    angle_deg: float

    def __post_init__(self) -> None:
        if not (self.b_px > 0 and self.a_px >= self.b_px):
            raise ValueError(
                f"EllipseState needs a_px >= b_px > 0, got a_px={self.a_px}, b_px={self.b_px}"
            )
        for name in ("cx_px", "cy_px", "angle_deg"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"EllipseState.{name} must be finite")


@dataclass(frozen=True)
class SceneStyle:
    """Look of the scene. Levels are grey levels (0-255) or fractions of the background.

    Parameters
    ----------
    background_level : float
        Background grey level at the image centre, before drift.
    vignetting : float
        Fractional intensity loss at the image corners (quadratic radial falloff).
    drift_amplitude : float
        Fractional amplitude of the slow illumination drift, ``1 + A sin(2 pi t / P)``.
    drift_period_s : float
        Period of the drift, s.
    rim_level : float
        Transmission of the dark rim, fraction of the local background.
    centre_level : float
        Transmission of the bright centre, fraction of the local background.
    rim_fraction : float
        Rim thickness as a fraction of the radius: the rim-to-centre transition is
        centred at normalised elliptic radius ``1 - rim_fraction``.
    rim_transition : float
        Width of that (smoothstep) transition in normalised radius.
    psf_sigma_px : float
        Gaussian PSF standard deviation, px.
    needle_width_px : float
        Needle bar width, px (0.7 mm at the demo scale).
    needle_level : float
        Transmission of the needle, fraction of the local background.
    needle_from : str
        Image edge the needle enters from: ``"top"``, ``"bottom"``, ``"left"``, ``"right"``.
    read_noise : float
        Read-noise standard deviation, grey levels.
    shot_gain : float
        Shot-noise variance per grey level (variance = read_noise^2 + shot_gain * I);
        the defaults give sigma ~ 3 grey levels at the background.
    """

    background_level: float = 200.0
    vignetting: float = 0.25
    drift_amplitude: float = 0.03
    drift_period_s: float = 2.0
    rim_level: float = 0.32
    centre_level: float = 0.95
    rim_fraction: float = 0.30
    rim_transition: float = 0.20
    psf_sigma_px: float = 0.7
    needle_width_px: float = 19.4
    needle_level: float = 0.18
    needle_from: str = "top"
    read_noise: float = 1.5
    shot_gain: float = 0.034

    def __post_init__(self) -> None:
        if not 0 < self.background_level <= 255:
            raise ValueError(f"background_level must be in (0, 255], got {self.background_level}")
        if not 0 <= self.vignetting < 1:
            raise ValueError(f"vignetting must be in [0, 1), got {self.vignetting}")
        if not 0 <= self.rim_level < 1:
            raise ValueError(f"rim_level must be in [0, 1), got {self.rim_level}")
        if not 0 < self.rim_fraction < 1 or not 0 < self.rim_transition < 2 * self.rim_fraction:
            raise ValueError("need 0 < rim_fraction < 1 and 0 < rim_transition < 2 rim_fraction")
        if self.psf_sigma_px <= 0:
            raise ValueError(f"psf_sigma_px must be > 0, got {self.psf_sigma_px}")
        if self.needle_from not in _NEEDLE_EDGES:
            raise ValueError(
                f"needle_from must be one of {_NEEDLE_EDGES}, got {self.needle_from!r}"
            )
        if self.read_noise < 0 or self.shot_gain < 0:
            raise ValueError("read_noise and shot_gain must be >= 0")


def ellipse_area_perimeter(a: float, b: float) -> tuple[float, float]:
    """Exact area and perimeter of an ellipse.

    Parameters
    ----------
    a, b : float
        Semi-axes (any length unit, either order).

    Returns
    -------
    area, perimeter : float
        ``pi a b`` and ``4 a E(m)`` with ``m = 1 - (b/a)^2`` (complete elliptic integral
        of the second kind, ``scipy.special.ellipe``), ``a >= b``. The effective radius of
        the paper (eq. 11) is ``2 area / perimeter``.
    """
    a, b = max(a, b), min(a, b)
    if b < 0 or not math.isfinite(a):
        raise ValueError(f"semi-axes must be finite and >= 0, got {a}, {b}")
    if a == 0:
        return 0.0, 0.0
    return math.pi * a * b, 4.0 * a * float(ellipe(1.0 - (b / a) ** 2))


def ellipse_bbox_half_extent_px(state: EllipseState) -> tuple[float, float]:
    """Half-width and half-height of the axis-aligned bounding box of an ellipse, px."""
    t = math.radians(state.angle_deg)
    c, s = math.cos(t), math.sin(t)
    hx = math.sqrt((state.a_px * c) ** 2 + (state.b_px * s) ** 2)
    hy = math.sqrt((state.a_px * s) ** 2 + (state.b_px * c) ** 2)
    return hx, hy


@lru_cache(maxsize=8)
def _vignette(height_px: int, width_px: int, vignetting: float) -> np.ndarray:
    """Relative illumination ``1 - v (r / r_corner)^2`` (float32, read-only)."""
    y = (np.arange(height_px, dtype=np.float32) - (height_px - 1) / 2) ** 2
    x = (np.arange(width_px, dtype=np.float32) - (width_px - 1) / 2) ** 2
    r2_corner = ((height_px - 1) / 2) ** 2 + ((width_px - 1) / 2) ** 2
    out = 1.0 - np.float32(vignetting / max(r2_corner, 1.0)) * (y[:, None] + x[None, :])
    out.setflags(write=False)
    return out


def _phi(z: np.ndarray) -> np.ndarray:
    """Standard normal CDF, ``0.5 (1 + erf(z / sqrt 2))``."""
    return 0.5 * (1.0 + erf(z * (1.0 / math.sqrt(2.0))))


def _phi_fast(z: np.ndarray) -> np.ndarray:
    """Standard normal CDF to within 2e-4, ~25x faster than ``erf`` (float32).

    ``0.5 (1 + tanh(sqrt(2/pi) (z + 0.044715 z^3)))``: odd about z = 0, so the 50 % level is
    exact, which is the property the truth relies on.
    """
    return 0.5 + 0.5 * np.tanh(
        np.float32(math.sqrt(2.0 / math.pi)) * (z + np.float32(0.044715) * (z * z * z))
    )


@lru_cache(maxsize=1)
def _gauss_lut() -> np.ndarray:
    """Standard-normal quantiles at (k + 0.5) / 65536: a 16-bit inverse-CDF noise table."""
    lut = ndtri((np.arange(65536, dtype=np.float64) + 0.5) / 65536).astype(np.float32)
    lut.setflags(write=False)
    return lut


def _lens_geometry(
    xs: np.ndarray, ys: np.ndarray, state: EllipseState, style: SceneStyle
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised elliptic radius, ``d / sigma`` and ``h / sigma`` on a grid (float32).

    ``rho = sqrt((u/a)^2 + (v/b)^2)``; ``h = rho / |grad rho|`` (px), so that the signed
    distance is ``d = (rho - 1) h``; a copy scaled by ``s`` about the centre has
    ``d_s = (rho - s) h / s`` exactly, which is what makes motion blur cheap.
    """
    t = math.radians(state.angle_deg)
    c, s = math.cos(t), math.sin(t)
    dx = xs - np.float32(state.cx_px)
    dy = ys - np.float32(state.cy_px)
    ua = (dx * np.float32(c / state.a_px)) + (dy * np.float32(s / state.a_px))
    vb = (dy * np.float32(c / state.b_px)) - (dx * np.float32(s / state.b_px))
    rho2 = ua * ua + vb * vb
    rho = np.sqrt(rho2)
    # |grad rho| = sqrt(u^2/a^4 + v^2/b^4) / rho; the floor keeps the centre finite, where
    # d is irrelevant anyway (deep inside, the edge term is 1).
    grad2 = ua * ua * np.float32(1 / state.a_px**2) + vb * vb * np.float32(1 / state.b_px**2)
    h_over_sigma = rho2 / (
        np.sqrt(np.maximum(grad2, np.float32(1e-18))) * np.float32(style.psf_sigma_px)
    )
    return rho, (rho - np.float32(1.0)) * h_over_sigma, h_over_sigma


def _inner_profile(rho: np.ndarray, style: SceneStyle) -> np.ndarray:
    """Lens transmission inside the outline: rim level near it, smoothstep to the centre."""
    z = (rho - np.float32(1.0 - style.rim_fraction)) * np.float32(
        1 / style.rim_transition
    ) + np.float32(0.5)
    z = np.clip(z, 0.0, 1.0)
    return np.float32(style.centre_level) + np.float32(style.rim_level - style.centre_level) * (
        z * z * (np.float32(3.0) - np.float32(2.0) * z)
    )


def _edge(d_over_sigma: np.ndarray) -> np.ndarray:
    """Fraction of the PSF inside the outline at signed distance d (positive outside)."""
    return _phi_fast(-np.clip(d_over_sigma, -6.0, 6.0))


def _scale_of_copy(state: EllipseState, ref: EllipseState) -> float | None:
    """``s`` if ``state`` is ``ref`` scaled by ``s`` about its centre, else None."""
    same = (
        abs(state.cx_px - ref.cx_px) < 1e-6
        and abs(state.cy_px - ref.cy_px) < 1e-6
        and abs(state.angle_deg - ref.angle_deg) < 1e-6
        and abs(state.a_px * ref.b_px - state.b_px * ref.a_px) < 1e-9 * ref.a_px * ref.b_px
    )
    return state.a_px / ref.a_px if same else None


def _lens_transmission(
    xs: np.ndarray,
    ys: np.ndarray,
    state: EllipseState,
    blur_states: Sequence[EllipseState],
    style: SceneStyle,
) -> np.ndarray:
    """Lens transmission averaged over ``state`` and ``blur_states`` on a grid, float32.

    Blur states that are scaled copies of ``state`` (what a growing bubble does within one
    exposure) reuse its geometry; the rim-to-centre transition is then taken from
    ``state`` (it is several px wide and smooth, so blurring it changes nothing visible).
    Any other state is evaluated in full.
    """
    rho, d_over_sigma, h_over_sigma = _lens_geometry(xs, ys, state, style)
    inner = _inner_profile(rho, style)
    dark = np.float32(1.0) - inner
    lens = np.float32(1.0) - dark * _edge(d_over_sigma)
    for st in blur_states:
        scale = _scale_of_copy(st, state)
        if scale is None:
            rho_k, d_k, _ = _lens_geometry(xs, ys, st, style)
            lens += np.float32(1.0) - (np.float32(1.0) - _inner_profile(rho_k, style)) * _edge(d_k)
        else:
            d_k = (rho - np.float32(scale)) * h_over_sigma * np.float32(1.0 / scale)
            lens += np.float32(1.0) - dark * _edge(d_k)
    if blur_states:
        lens *= np.float32(1.0 / (1 + len(blur_states)))
    return lens


def _needle_transmission(
    height_px: int, width_px: int, tip_xy_px: tuple[float, float], style: SceneStyle
) -> tuple[slice, slice, np.ndarray]:
    """Needle transmission inside its bounding box: (row slice, column slice, values)."""
    tx, ty = tip_xy_px
    half = style.needle_width_px / 2
    margin = 4.0 * style.psf_sigma_px + 1.0
    sig = style.psf_sigma_px
    vertical = style.needle_from in ("top", "bottom")
    across_c, along_c = (tx, ty) if vertical else (ty, tx)
    n_across, n_along = (width_px, height_px) if vertical else (height_px, width_px)
    a0 = max(0, int(math.floor(across_c - half - margin)))
    a1 = min(n_across, int(math.ceil(across_c + half + margin)) + 1)
    if style.needle_from in ("top", "left"):
        l0, l1 = 0, min(n_along, int(math.ceil(along_c + margin)) + 1)
    else:
        l0, l1 = max(0, int(math.floor(along_c - margin))), n_along
    if a0 >= a1 or l0 >= l1:
        return slice(0, 0), slice(0, 0), np.ones((0, 0))
    across = np.arange(a0, a1, dtype=np.float64)
    along = np.arange(l0, l1, dtype=np.float64)
    # A bar of width w convolved with the PSF across, a half-line ending at the tip along.
    prof_across = _phi((half - (across - across_c)) / sig) - _phi(
        (-half - (across - across_c)) / sig
    )
    sign = 1.0 if style.needle_from in ("top", "left") else -1.0
    prof_along = _phi(sign * (along_c - along) / sig)
    cover = prof_along[:, None] * prof_across[None, :]
    trans = 1.0 - (1.0 - style.needle_level) * cover
    if vertical:
        return slice(l0, l1), slice(a0, a1), trans
    return slice(a0, a1), slice(l0, l1), trans.T


def render_frame(
    height_px: int,
    width_px: int,
    ellipse: EllipseState | None,
    *,
    style: SceneStyle | None = None,
    time_s: float = 0.0,
    needle_tip_xy_px: tuple[float, float] | None = None,
    blur_states: Sequence[EllipseState] = (),
    rng: np.random.Generator | None = None,
    quantize: bool = True,
) -> np.ndarray:
    """Render one grayscale frame.

    Parameters
    ----------
    height_px, width_px : int
        Frame size, px.
    ellipse : EllipseState or None
        The bubble at the frame time (exposure mid-point); None for a frame without bubble.
    style : SceneStyle, optional
        Scene look; ``SceneStyle()`` by default.
    time_s : float
        Movie time, s; drives the illumination drift only.
    needle_tip_xy_px : (float, float) or None
        Needle tip (x, y), px; None draws no needle.
    blur_states : sequence of EllipseState
        Further sub-exposure states; the lens is averaged over ``ellipse`` and these.
        Ignored when ``ellipse`` is None.
    rng : numpy.random.Generator or None
        Source of sensor noise; None renders without noise.
    quantize : bool
        True: round and clip to uint8. False: return the float32 intensity (grey levels),
        for geometry tests.

    Returns
    -------
    numpy.ndarray
        (height_px, width_px) uint8 (or float32 when ``quantize`` is False).

    Notes
    -----
    The lens is evaluated only inside the bounding box of all its states plus a PSF
    margin of ``4 sigma + 1`` px, which is what keeps a 1920x1080 frame to ~20 ms.
    """
    if int(height_px) != height_px or int(width_px) != width_px or height_px < 2 or width_px < 2:
        raise ValueError(f"frame size must be integers >= 2, got {height_px} x {width_px}")
    height_px, width_px = int(height_px), int(width_px)
    style = style or SceneStyle()
    drift = 1.0 + style.drift_amplitude * math.sin(2.0 * math.pi * time_s / style.drift_period_s)
    image = _vignette(height_px, width_px, style.vignetting) * np.float32(
        style.background_level * drift
    )

    if ellipse is not None:
        states = (ellipse, *blur_states)
        margin = 4.0 * style.psf_sigma_px + 1.0
        x0, y0, x1, y1 = math.inf, math.inf, -math.inf, -math.inf
        for st in states:
            hx, hy = ellipse_bbox_half_extent_px(st)
            x0, x1 = min(x0, st.cx_px - hx), max(x1, st.cx_px + hx)
            y0, y1 = min(y0, st.cy_px - hy), max(y1, st.cy_px + hy)
        c0 = max(0, int(math.floor(x0 - margin)))
        c1 = min(width_px, int(math.ceil(x1 + margin)) + 1)
        r0 = max(0, int(math.floor(y0 - margin)))
        r1 = min(height_px, int(math.ceil(y1 + margin)) + 1)
        if c0 < c1 and r0 < r1:
            xs = np.arange(c0, c1, dtype=np.float32)[None, :]
            ys = np.arange(r0, r1, dtype=np.float32)[:, None]
            image[r0:r1, c0:c1] *= _lens_transmission(xs, ys, ellipse, blur_states, style)

    if needle_tip_xy_px is not None:
        rows, cols, trans = _needle_transmission(height_px, width_px, needle_tip_xy_px, style)
        image[rows, cols] *= trans.astype(np.float32)

    if rng is not None:
        # Gaussian noise through a 16-bit inverse-CDF table: 4x faster than
        # standard_normal and exact to the 1/65536 quantile (tails cut at 4.3 sigma).
        # In-place steps: at 1920x1080 every full-frame temporary costs ~1-2 ms.
        sigma = image * np.float32(style.shot_gain)
        sigma += np.float32(style.read_noise**2)
        np.sqrt(sigma, out=sigma)
        noise = np.take(_gauss_lut(), rng.integers(0, 65536, size=image.size, dtype=np.uint16))
        noise = noise.reshape(image.shape)
        noise *= sigma
        image += noise
    if not quantize:
        return image
    np.rint(image, out=image)
    np.clip(image, 0, 255, out=image)
    return image.astype(np.uint8)
