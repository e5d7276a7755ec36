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

Outlines other than ellipses (``EllipseState.shape``, an :class:`OutlineShape`)
-------------------------------------------------------------------------------
- In the ellipse's own frame (u along the major axis, v along the minor), the outline is
  the parametric curve ``(u, v) = (1 + eps) (a cos phi, b s(phi))`` with
  ``s(phi) = sign(sin phi) |sin phi|^(2 p)`` and ``eps = sum_k A_k cos(k psi + psi_k)``,
  ``psi = atan2(s(phi), cos phi)`` (``= phi`` for the ellipse; smooth at sharp tips).
  ``p = 0.5`` is the ellipse; ``p = 1`` a lens of two parabolic arcs meeting at sharp tips
  (a penny-shaped crack seen edge-on: ``|v| = b (1 - (u/a)^2)^p``). Low modes of large
  amplitude are lobes, modes 3-20 of ~1 % are the boundary roughness. The shape is
  relative, so it scales with the bubble (static per bubble).
- It is rendered through the gauge ``rho = r / R(theta)`` (``R`` the outline's polar radius,
  tabulated on 4096 angles and interpolated linearly): ``rho`` is homogeneous of degree 1
  about the centre, so the first-order distance ``d = (rho - 1) r / sqrt(1 + (R'/R)^2)``
  is exact on the outline and scaled copies (motion blur) keep their fast path. The
  interpolation moves the drawn outline by < 1e-3 px for the shapes of the families.
- Truth (:func:`outline_area_perimeter`): ``A = (1/2) closed-integral (u v' - v u') dphi``
  and ``P = closed-integral |(u', v')| dphi`` on the parametric curve with analytic
  derivatives (trapezoid rule, spectrally exact for smooth periodic integrands; 65536
  points when the tips are sharp). The axes and AR of such a bubble are those of its
  underlying ellipse (a, b).
- ``EllipseState.interior`` (an :class:`InteriorTexture`) adds dark crack lines and bright
  specks inside the bubble, in units of the semi-axes (static, scales with the bubble),
  faded out before the outline (normalised radius 0.88-0.93) so the outline stays the truth.
- ``render_frame(marks=...)`` draws objects that are not the bubble: discs (dust, an
  occluder in front of the bubble) and line segments (crack-like remnants left in the gel
  after the collapse), each with a PSF-blurred edge. ``gain`` scales the whole frame (a
  flash frame). ``SceneStyle.speckle_contrast`` multiplies the frame by a static speckle
  field (the gel's own texture), drawn from ``speckle_seed``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import ellipe, erf, ndtri

__all__ = [
    "Disc",
    "EllipseState",
    "InteriorTexture",
    "Line",
    "OutlineShape",
    "SceneStyle",
    "ellipse_area_perimeter",
    "ellipse_bbox_half_extent_px",
    "lobed_outline",
    "outline_area_perimeter",
    "outline_polar_radius",
    "penny_outline",
    "remnant_cracks",
    "render_frame",
    "rough_outline",
    "textured_interior",
]

_NEEDLE_EDGES = ("top", "bottom", "left", "right")


@dataclass(frozen=True)
class OutlineShape:
    """Departure of a bubble's outline from its ellipse (relative, static per bubble).

    Parameters
    ----------
    modes : tuple of int
        Fourier modes ``k`` of the relative radial perturbation ``eps(phi)`` (phi is the
        ellipse's parametric angle).
    amplitudes : tuple of float
        ``A_k``, fractions of the radius; ``sum |A_k| < 0.9`` keeps the outline star-shaped.
    phases_rad : tuple of float
        ``psi_k``, rad.
    tip_exponent : float
        ``p`` in ``|v| = b (1 - (u/a)^2)^p``: 0.5 is the ellipse, 1 a sharp-tipped lens
        (penny-shaped crack seen edge-on), up to 2.
    """

    modes: tuple[int, ...] = ()
    amplitudes: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()
    tip_exponent: float = 0.5

    def __post_init__(self) -> None:
        if not len(self.modes) == len(self.amplitudes) == len(self.phases_rad):
            raise ValueError("OutlineShape needs as many amplitudes and phases as modes")
        if any(int(k) != k or k < 1 for k in self.modes):
            raise ValueError(f"OutlineShape modes must be integers >= 1, got {self.modes}")
        if sum(abs(a) for a in self.amplitudes) >= 0.9:
            raise ValueError("OutlineShape: sum of |amplitudes| must be < 0.9")
        if not 0.5 <= self.tip_exponent <= 2.0:
            raise ValueError(f"tip_exponent must be in [0.5, 2], got {self.tip_exponent}")

    @property
    def is_ellipse(self) -> bool:
        """True when the outline is the plain ellipse."""
        return self.tip_exponent == 0.5 and not any(self.amplitudes)

    @property
    def rms(self) -> float:
        """RMS of the relative radial perturbation, ``sqrt(sum A_k^2 / 2)``."""
        return math.sqrt(sum(a * a for a in self.amplitudes) / 2.0)

    def curve(self, a: float, b: float, phi: np.ndarray) -> tuple[np.ndarray, ...]:
        """``u, v, du/dphi, dv/dphi`` of the outline in the ellipse frame (float64).

        The perturbation is a function of ``psi = atan2(s(phi), cos phi)`` (``psi = phi``
        for the ellipse), which keeps it smooth in the polar angle at sharp tips.
        """
        phi = np.asarray(phi, dtype=float)
        sin, cos = np.sin(phi), np.cos(phi)
        p2 = 2.0 * self.tip_exponent
        if self.tip_exponent == 0.5:
            s, ds = sin, cos
            psi, dpsi = phi, np.ones_like(phi)
        else:
            s = np.sign(sin) * np.abs(sin) ** p2
            ds = p2 * np.abs(sin) ** (p2 - 1.0) * cos
            psi = np.arctan2(s, cos)
            dpsi = (cos * ds + s * sin) / (cos * cos + s * s)
        eps = np.zeros_like(phi)
        deps = np.zeros_like(phi)
        for k, amp, ph in zip(self.modes, self.amplitudes, self.phases_rad, strict=True):
            eps += amp * np.cos(k * psi + ph)
            deps -= amp * k * np.sin(k * psi + ph)
        deps *= dpsi
        g = 1.0 + eps
        return a * g * cos, b * g * s, a * (deps * cos - g * sin), b * (deps * s + g * ds)


_ELLIPSE = OutlineShape()


def rough_outline(
    rms: float,
    rng: np.random.Generator,
    *,
    modes: tuple[int, int] = (3, 20),
    spectral_slope: float = 1.0,
    base: OutlineShape | None = None,
) -> OutlineShape:
    """Static boundary roughness: modes ``modes[0]..modes[1]``, amplitudes ``~ k^-slope``
    with random phases, scaled to an RMS of ``rms`` (fraction of the radius), added to
    ``base`` (an ellipse by default)."""
    base = base or _ELLIPSE
    if rms < 0:
        raise ValueError(f"roughness rms must be >= 0, got {rms}")
    if rms == 0:
        return base
    ks = np.arange(int(modes[0]), int(modes[1]) + 1)
    amp = ks.astype(float) ** -spectral_slope
    amp *= rms / math.sqrt(float(np.sum(amp**2)) / 2.0)
    phases = rng.uniform(0.0, 2.0 * math.pi, size=len(ks))
    return OutlineShape(
        base.modes + tuple(int(k) for k in ks),
        base.amplitudes + tuple(float(x) for x in amp),
        base.phases_rad + tuple(float(x) for x in phases),
        base.tip_exponent,
    )


def lobed_outline(
    n_lobes: int, amplitude: float, *, phase_rad: float = 0.0, base: OutlineShape | None = None
) -> OutlineShape:
    """``n_lobes`` lobes of relative amplitude ``amplitude`` added to ``base``."""
    base = base or _ELLIPSE
    return OutlineShape(
        base.modes + (int(n_lobes),),
        base.amplitudes + (float(amplitude),),
        base.phases_rad + (float(phase_rad),),
        base.tip_exponent,
    )


def penny_outline(tip_exponent: float = 1.0, *, base: OutlineShape | None = None) -> OutlineShape:
    """A penny-shaped (planar) crack seen edge-on: ``|v| = b (1 - (u/a)^2)^p``, sharp tips
    for ``p > 0.5``; draw it with a large AR (very flat). Seen face-on, a penny crack is a
    near-circular disc of low contrast: an ellipse of AR ~1 with a faint ``SceneStyle``."""
    base = base or _ELLIPSE
    return OutlineShape(base.modes, base.amplitudes, base.phases_rad, float(tip_exponent))


def outline_area_perimeter(
    a: float, b: float, shape: OutlineShape | None = None, *, n: int | None = None
) -> tuple[float, float]:
    """Exact area and perimeter of an outline (any length unit).

    The plain ellipse uses :func:`ellipse_area_perimeter`; any other shape the trapezoid
    rule on its parametric curve with analytic derivatives (``n`` points: 4096 for smooth
    shapes, where the rule is spectrally exact, 65536 when the tips are sharp).
    """
    if shape is None or shape.is_ellipse:
        return ellipse_area_perimeter(a, b)
    if n is None:
        n = 4096 if shape.tip_exponent == 0.5 else 65536
    phi = np.arange(n) * (2.0 * math.pi / n)
    u, v, du, dv = shape.curve(a, b, phi)
    area = 0.5 * float(np.sum(u * dv - v * du)) * (2.0 * math.pi / n)
    perim = float(np.sum(np.hypot(du, dv))) * (2.0 * math.pi / n)
    return area, perim


_N_TABLE = 4096


@lru_cache(maxsize=64)
def _polar_table(a: float, b: float, shape: OutlineShape) -> tuple[np.ndarray, np.ndarray]:
    """``R(theta)`` and ``R'(theta)`` on ``_N_TABLE + 1`` uniform angles in [-pi, pi] (float32)."""
    n_par = 2 * _N_TABLE
    phi = (np.arange(n_par) + 0.5) * (2.0 * math.pi / n_par) - math.pi
    u, v, _, _ = shape.curve(a, b, phi)
    theta = np.unwrap(np.arctan2(v, u))
    r = np.hypot(u, v)
    grid = np.arange(_N_TABLE + 1) * (2.0 * math.pi / _N_TABLE) - math.pi
    big = np.interp(grid, theta, r, period=2.0 * math.pi)
    h = 2.0 * math.pi / _N_TABLE
    core = big[:-1]
    d_big = (np.roll(core, -1) - np.roll(core, 1)) / (2.0 * h)
    d_big = np.append(d_big, d_big[0])
    out = big.astype(np.float32), d_big.astype(np.float32)
    for x in out:
        x.setflags(write=False)
    return out


def outline_polar_radius(state: EllipseState, theta_rad: np.ndarray) -> np.ndarray:
    """Polar radius (px) of the drawn outline at angles from +x towards +y about the centre."""
    shape = state.shape or _ELLIPSE
    t = np.asarray(theta_rad, dtype=float) - math.radians(state.angle_deg)
    if shape.is_ellipse:
        return 1.0 / np.hypot(np.cos(t) / state.a_px, np.sin(t) / state.b_px)
    r_tab, _ = _polar_table(state.a_px, state.b_px, shape)
    grid = np.arange(_N_TABLE + 1) * (2.0 * math.pi / _N_TABLE) - math.pi
    return np.interp((t + math.pi) % (2.0 * math.pi) - math.pi, grid, r_tab.astype(float))


@dataclass(frozen=True)
class InteriorTexture:
    """Crack lines and specks inside a bubble, in units of its semi-axes (ellipse frame).

    Parameters
    ----------
    segments : tuple of (u0, v0, u1, v1)
        Crack-line segments; ``u`` in units of ``a``, ``v`` of ``b``.
    crack_width_px : float
        Gaussian sigma of a crack line's darkness profile, px.
    crack_level : float
        Transmission on a crack line (fraction of the lens there).
    specks : tuple of (u, v, radius_px, gain)
        Bright specks: centre (units of a, b), Gaussian radius (px), peak gain (> 1).
    """

    segments: tuple[tuple[float, float, float, float], ...] = ()
    crack_width_px: float = 0.7
    crack_level: float = 0.55
    specks: tuple[tuple[float, float, float, float], ...] = ()


def textured_interior(
    rng: np.random.Generator, *, n_cracks: int = 6, n_specks: int = 12, crack_level: float = 0.55
) -> InteriorTexture:
    """Random branched crack lines (3-segment polylines from random interior points, one
    branch each) and bright specks, all within 0.8 of the normalised radius."""
    segments = []
    for _ in range(n_cracks):
        r0, t0 = 0.75 * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        u, v = r0 * math.cos(t0), r0 * math.sin(t0)
        heading = rng.uniform(0, 2 * math.pi)
        for j in range(4):
            step = rng.uniform(0.06, 0.18)
            h = heading + rng.normal(0.0, 0.5) + (1.2 if j == 3 else 0.0)
            u1, v1 = u + step * math.cos(h), v + step * math.sin(h)
            scale = max(1.0, math.hypot(u1, v1) / 0.8)
            u1, v1 = u1 / scale, v1 / scale
            segments.append((u, v, u1, v1))
            if j < 2:
                u, v, heading = u1, v1, h
    specks = []
    for _ in range(n_specks):
        r0, t0 = 0.8 * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        specks.append(
            (r0 * math.cos(t0), r0 * math.sin(t0), rng.uniform(0.6, 1.5), rng.uniform(1.2, 1.6))
        )
    return InteriorTexture(tuple(segments), 0.7, float(crack_level), tuple(specks))


@dataclass(frozen=True)
class Disc:
    """A disc in front of the scene (dust, an occluder): centre, radius (px), transmission."""

    cx_px: float
    cy_px: float
    r_px: float
    level: float


@dataclass(frozen=True)
class Line:
    """A dark line segment (a crack left in the gel): ends (px), Gaussian sigma (px), transmission."""

    x0_px: float
    y0_px: float
    x1_px: float
    y1_px: float
    width_px: float
    level: float


def remnant_cracks(
    rng: np.random.Generator,
    centre_xy_px: tuple[float, float],
    radius_px: float,
    *,
    n_branches: int = 4,
    level: float = 0.45,
) -> tuple[Line, ...]:
    """Crack-like remnants after a collapse: ``n_branches`` branched, jagged dark lines
    radiating from near the collapse site, each up to ``radius_px`` long."""
    lines = []
    cx, cy = centre_xy_px
    for _ in range(n_branches):
        heading = rng.uniform(0, 2 * math.pi)
        x, y = cx + rng.normal(0, 0.1 * radius_px), cy + rng.normal(0, 0.1 * radius_px)
        n_seg = int(rng.integers(3, 7))
        for j in range(n_seg):
            step = radius_px / n_seg * rng.uniform(0.6, 1.3)
            heading += rng.normal(0.0, 0.35)
            x1, y1 = x + step * math.cos(heading), y + step * math.sin(heading)
            width = rng.uniform(0.6, 1.6)
            lines.append(Line(x, y, x1, y1, width, level))
            if j == n_seg // 2:  # one side branch
                hb = heading + rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.1)
                lb = 0.5 * step * rng.uniform(1, 3)
                lines.append(
                    Line(x1, y1, x1 + lb * math.cos(hb), y1 + lb * math.sin(hb), width * 0.7, level)
                )
            x, y = x1, y1
    return tuple(lines)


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
    shape : OutlineShape or None
        Departure of the outline from the ellipse (roughness, lobes, sharp tips); None is
        the ellipse. The axes stay those of the underlying ellipse.
    interior : InteriorTexture or None
        Crack lines and specks inside the bubble.
    """

    cx_px: float
    cy_px: float
    a_px: float
    b_px: float
    angle_deg: float
    shape: OutlineShape | None = None
    interior: InteriorTexture | None = None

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
    speckle_contrast : float
        Relative standard deviation of a static multiplicative speckle field over the
        whole frame (the gel's texture); 0 = none.
    speckle_size_px : float
        Correlation length (Gaussian sigma) of the speckle, px.
    speckle_seed : int
        Seed of the speckle field (static: the same in every frame of a movie).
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
    speckle_contrast: float = 0.0
    speckle_size_px: float = 1.5
    speckle_seed: int = 0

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
        if not 0 <= self.speckle_contrast < 0.5 or self.speckle_size_px <= 0:
            raise ValueError("need 0 <= speckle_contrast < 0.5 and speckle_size_px > 0")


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


@lru_cache(maxsize=4)
def _speckle(height_px: int, width_px: int, contrast: float, size_px: float, seed: int):
    """Static multiplicative speckle ``1 + contrast * n`` (n: unit-sd smoothed noise)."""
    from scipy.ndimage import gaussian_filter

    field = gaussian_filter(
        np.random.default_rng(seed).standard_normal((height_px, width_px)), size_px, mode="wrap"
    )
    field *= contrast / max(float(field.std()), 1e-12)
    out = np.clip(1.0 + field, 0.05, None).astype(np.float32)
    out.setflags(write=False)
    return out


def _half_extent(state: EllipseState) -> tuple[float, float]:
    """Half-width and half-height of a box that holds the drawn outline, px."""
    hx, hy = ellipse_bbox_half_extent_px(state)
    if state.shape is not None:
        grow = 1.0 + sum(abs(x) for x in state.shape.amplitudes)
        hx, hy = hx * grow, hy * grow
    return hx, hy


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


def _ellipse_frame(
    xs: np.ndarray, ys: np.ndarray, state: EllipseState
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel grid in the bubble's frame (float32, px): ``u`` along the major axis, ``v``
    along the minor one, from the centre."""
    t = math.radians(state.angle_deg)
    c, s = math.cos(t), math.sin(t)
    dx = xs - np.float32(state.cx_px)
    dy = ys - np.float32(state.cy_px)
    return dx * np.float32(c) + dy * np.float32(s), dy * np.float32(c) - dx * np.float32(s)


def _shaped_geometry(
    xs: np.ndarray, ys: np.ndarray, state: EllipseState, style: SceneStyle
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`_lens_geometry` for an :class:`OutlineShape`: gauge ``rho = r / R(theta)``,
    ``h = r / sqrt(1 + (R'/R)^2)``, so ``d = (rho - 1) h`` (exact on the outline)."""
    u, v = _ellipse_frame(xs, ys, state)
    r = np.sqrt(u * u + v * v)
    r_tab, dr_tab = _polar_table(state.a_px, state.b_px, state.shape)
    pos = (np.arctan2(v, u) + np.float32(math.pi)) * np.float32(_N_TABLE / (2.0 * math.pi))
    i0 = np.clip(pos.astype(np.int32), 0, _N_TABLE - 1)
    w = pos - i0
    big_r = r_tab[i0] * (np.float32(1.0) - w) + r_tab[i0 + 1] * w
    d_r = dr_tab[i0] * (np.float32(1.0) - w) + dr_tab[i0 + 1] * w
    rho = r / big_r
    q = d_r / big_r
    h_over_sigma = r / (np.sqrt(np.float32(1.0) + q * q) * np.float32(style.psf_sigma_px))
    return rho, (rho - np.float32(1.0)) * h_over_sigma, h_over_sigma


def _geometry(xs, ys, state: EllipseState, style: SceneStyle):
    if state.shape is None or state.shape.is_ellipse:
        return _lens_geometry(xs, ys, state, style)
    return _shaped_geometry(xs, ys, state, style)


def _interior_transmission(
    xs: np.ndarray, ys: np.ndarray, state: EllipseState, rho: np.ndarray
) -> np.ndarray:
    """Crack lines (dark) and specks (bright) of ``state.interior``, faded out at rho 0.88-0.93."""
    tex = state.interior
    u, v = _ellipse_frame(xs, ys, state)
    t = math.radians(state.angle_deg)
    c, s = math.cos(t), math.sin(t)  # the marks' image positions (window below)
    shape = np.broadcast(u, v).shape
    dark = np.zeros(shape, dtype=np.float32)
    bright = np.zeros(shape, dtype=np.float32)
    x_first, y_first = float(xs.flat[0]), float(ys.flat[0])

    def window(px, py, reach):
        """Slices of the grid within ``reach`` px of the image points (px, py)."""
        gx, gy = state.cx_px + px * c - py * s - x_first, state.cy_px + px * s + py * c - y_first
        c0, c1 = max(0, int(math.floor(min(gx) - reach))), int(math.ceil(max(gx) + reach)) + 1
        r0, r1 = max(0, int(math.floor(min(gy) - reach))), int(math.ceil(max(gy) + reach)) + 1
        return slice(r0, min(r1, shape[0])), slice(c0, min(c1, shape[1]))

    uu, vv = np.broadcast_to(u, shape), np.broadcast_to(v, shape)
    reach = 4.0 * tex.crack_width_px + 1.0
    for u0, v0, u1, v1 in tex.segments:
        p0 = (u0 * state.a_px, v0 * state.b_px)
        p1 = (u1 * state.a_px, v1 * state.b_px)
        rows, cols = window(np.array([p0[0], p1[0]]), np.array([p0[1], p1[1]]), reach)
        if rows.start >= rows.stop or cols.start >= cols.stop:
            continue
        su, sv = uu[rows, cols], vv[rows, cols]
        sx, sy = p1[0] - p0[0], p1[1] - p0[1]
        seg2 = max(sx * sx + sy * sy, 1e-12)
        tt = np.clip(((su - p0[0]) * sx + (sv - p0[1]) * sy) / np.float32(seg2), 0.0, 1.0)
        ex, ey = su - (p0[0] + tt * sx), sv - (p0[1] + tt * sy)
        prof = np.exp(-(ex * ex + ey * ey) / np.float32(2 * tex.crack_width_px**2))
        np.maximum(dark[rows, cols], prof, out=dark[rows, cols])
    for su0, sv0, rad, gain in tex.specks:
        pu, pv = su0 * state.a_px, sv0 * state.b_px
        rows, cols = window(np.array([pu]), np.array([pv]), 4.0 * rad + 1.0)
        if rows.start >= rows.stop or cols.start >= cols.stop:
            continue
        ex, ey = uu[rows, cols] - np.float32(pu), vv[rows, cols] - np.float32(pv)
        bright[rows, cols] += np.float32(gain - 1.0) * np.exp(
            -(ex * ex + ey * ey) / np.float32(2 * rad**2)
        )
    fade = np.clip((np.float32(0.93) - rho) * np.float32(1 / 0.05), 0.0, 1.0)
    out = np.float32(1.0) - np.float32(1.0 - tex.crack_level) * dark + bright
    return np.float32(1.0) + (out - np.float32(1.0)) * fade


def _marks_transmission(image: np.ndarray, marks, psf_sigma_px: float) -> None:
    """Multiply ``image`` in place by the transmission of discs and lines."""
    h, w = image.shape
    for mk in marks:
        if isinstance(mk, Disc):
            reach = mk.r_px + 4.0 * psf_sigma_px + 1.0
            x0, x1, y0, y1 = mk.cx_px - reach, mk.cx_px + reach, mk.cy_px - reach, mk.cy_px + reach
        elif isinstance(mk, Line):
            reach = 4.0 * mk.width_px + 1.0
            x0, x1 = min(mk.x0_px, mk.x1_px) - reach, max(mk.x0_px, mk.x1_px) + reach
            y0, y1 = min(mk.y0_px, mk.y1_px) - reach, max(mk.y0_px, mk.y1_px) + reach
        else:
            raise TypeError(f"marks must be Disc or Line, got {type(mk).__name__}")
        c0, c1 = max(0, int(math.floor(x0))), min(w, int(math.ceil(x1)) + 1)
        r0, r1 = max(0, int(math.floor(y0))), min(h, int(math.ceil(y1)) + 1)
        if c0 >= c1 or r0 >= r1:
            continue
        xs = np.arange(c0, c1, dtype=np.float32)[None, :]
        ys = np.arange(r0, r1, dtype=np.float32)[:, None]
        if isinstance(mk, Disc):
            dist = np.sqrt((xs - mk.cx_px) ** 2 + (ys - mk.cy_px) ** 2)
            cover = _edge((dist - np.float32(mk.r_px)) * np.float32(1 / psf_sigma_px))
        else:
            sx, sy = mk.x1_px - mk.x0_px, mk.y1_px - mk.y0_px
            L2 = max(sx * sx + sy * sy, 1e-12)
            tt = np.clip(((xs - mk.x0_px) * sx + (ys - mk.y0_px) * sy) / np.float32(L2), 0.0, 1.0)
            ex, ey = xs - (mk.x0_px + tt * sx), ys - (mk.y0_px + tt * sy)
            cover = np.exp(-(ex * ex + ey * ey) / np.float32(2 * mk.width_px**2))
        image[r0:r1, c0:c1] *= np.float32(1.0) - np.float32(1.0 - mk.level) * cover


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
        and state.shape == ref.shape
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
    rho, d_over_sigma, h_over_sigma = _geometry(xs, ys, state, style)
    inner = _inner_profile(rho, style)
    dark = np.float32(1.0) - inner
    lens = np.float32(1.0) - dark * _edge(d_over_sigma)
    for st in blur_states:
        scale = _scale_of_copy(st, state)
        if scale is None:
            rho_k, d_k, _ = _geometry(xs, ys, st, style)
            lens += np.float32(1.0) - (np.float32(1.0) - _inner_profile(rho_k, style)) * _edge(d_k)
        else:
            d_k = (rho - np.float32(scale)) * h_over_sigma * np.float32(1.0 / scale)
            lens += np.float32(1.0) - dark * _edge(d_k)
    if blur_states:
        lens *= np.float32(1.0 / (1 + len(blur_states)))
    if state.interior is not None:
        lens *= _interior_transmission(xs, ys, state, rho)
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


# Long by its numpydoc (one entry per drawing option); the body draws in named steps.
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
    marks: Sequence[Disc | Line] = (),
    gain: float = 1.0,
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
    marks : sequence of Disc or Line
        Objects in front of the scene (dust, occluders, crack-like remnants), drawn after
        the bubble and the needle.
    gain : float
        Illumination gain of this frame (a flash frame: > 1), applied before the noise.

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
        style.background_level * drift * gain
    )
    if style.speckle_contrast > 0:
        image *= _speckle(
            height_px, width_px, style.speckle_contrast, style.speckle_size_px, style.speckle_seed
        )

    if ellipse is not None:
        r0, r1, c0, c1 = _lens_window((ellipse, *blur_states), style, height_px, width_px)
        if c0 < c1 and r0 < r1:
            xs = np.arange(c0, c1, dtype=np.float32)[None, :]
            ys = np.arange(r0, r1, dtype=np.float32)[:, None]
            image[r0:r1, c0:c1] *= _lens_transmission(xs, ys, ellipse, blur_states, style)

    if needle_tip_xy_px is not None:
        rows, cols, trans = _needle_transmission(height_px, width_px, needle_tip_xy_px, style)
        image[rows, cols] *= trans.astype(np.float32)
    if marks:
        _marks_transmission(image, marks, style.psf_sigma_px)

    if rng is not None:
        _add_sensor_noise(image, style, rng)
    if not quantize:
        return image
    np.rint(image, out=image)
    np.clip(image, 0, 255, out=image)
    return image.astype(np.uint8)


def _lens_window(
    states: tuple[EllipseState, ...], style: SceneStyle, height_px: int, width_px: int
) -> tuple[int, int, int, int]:
    """Rows ``r0:r1`` and columns ``c0:c1`` that the bubble's states and their blur
    reach, clipped to the frame (empty when the bubble lies outside it)."""
    margin = 4.0 * style.psf_sigma_px + 1.0
    x0, y0, x1, y1 = math.inf, math.inf, -math.inf, -math.inf
    for st in states:
        hx, hy = _half_extent(st)
        x0, x1 = min(x0, st.cx_px - hx), max(x1, st.cx_px + hx)
        y0, y1 = min(y0, st.cy_px - hy), max(y1, st.cy_px + hy)
    c0 = max(0, int(math.floor(x0 - margin)))
    c1 = min(width_px, int(math.ceil(x1 + margin)) + 1)
    r0 = max(0, int(math.floor(y0 - margin)))
    r1 = min(height_px, int(math.ceil(y1 + margin)) + 1)
    return r0, r1, c0, c1


def _add_sensor_noise(image: np.ndarray, style: SceneStyle, rng: np.random.Generator) -> None:
    """Shot and read noise added in place (float32 image, grey levels)."""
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
