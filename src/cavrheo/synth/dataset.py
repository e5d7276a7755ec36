"""The synthetic demo dataset: movies, Arduino logs, materials curves and their truth.

The demo is laid out like a lab folder (DESIGN.md, "Demo dataset layout") and is the
ground truth of every accuracy test: each sample's truth is drawn from the paper's tables
and written in the pipeline's own column names next to the movie and log drawn from it.

Samples
-------
2 gels (``E``, ``VE``) x 6 rates (500 ... 8000 ul/min) x 3 batches, ids
``{gel}_{rate:04d}_b{batch}``. Every draw of a sample comes from
``np.random.default_rng([seed, crc32(sample), stream])`` with separate streams for the
truth (0), the sensor noise of the movie (1) and the pressure log (2), so the truth does
not depend on the resolution, codec or how the frames are rendered.

Per-sample truth (paper tables)
-------------------------------
- Growth law (eq. 12) ``R_eff(t) = R0 + R1 (1 - exp(-t/tau))`` with Table 4's R0, R1, tau
  for the gel and rate, each times an independent lognormal batch factor (sigma 0.05).
- ``Pc`` from Table 3 (normal, mean +/- sd, clipped to +/- 2 sd);
  ``Gc = 3 Pc^2 r / (pi E)`` (eq. 10), r = 150 um, E = 12.58 kPa (E) or 13.09 kPa (VE).
- ``t_init_s`` (start of inflation to onset, pressure clock) = ``4000 / rate`` s times
  U(0.9, 1.1): inversely proportional to the rate (Fig. 2D).
- Growth window: t = 0 is the first frame with the bubble, which appears at R0; it lasts
  ``T = max(4 tau, 100 ms)`` rounded to whole frames (``n_growth`` intervals, so the growth
  frames are ``onset_frame ... peak_frame = onset_frame + n_growth``). The last growth
  frame, ``peak_frame``, is the last frame before the pressure peak (``t_collapse_s`` on
  the pressure clock, half a frame later, when the bubble starts to shrink).
- Collapse: the bubble shrinks linearly (shape and angle kept) from ``R_eff(T)`` starting
  half a frame after the last growth frame, reaching zero ``n_shrink`` (1 or 2) frames
  later; ``collapse_frame`` is the first frame without bubble. The shrinking frames
  (``phase = "collapse"`` in the frame truth) are drawn, heavily motion-blurred, and listed
  as detected with their true size; they are not part of the growth law.
- Pre-roll of 20-40 frames without bubble (the needle is there), 10-20 frames after the
  collapse.

Pressure model (``pressure_model``)
-----------------------------------
- ``ramp`` (default): the pressure log follows :mod:`cavrheo.synth.pressure`'s ramp and
  concave plateau to Table 3's Pc. It is not a solution of any pressure balance.
- ``balance``: during the growth window the pressure is the spherical balance of
  :mod:`cavrheo.rheometry` (neo-Hookean thick sphere whose stress-free radius is the
  growth law's R0, as in the paper's eq. 15; outer radius 7 mm, Kelvin-Voigt viscosity,
  surface tension 0.072 N/m, inertia with rho = 1000 kg/m^3) along the drawn growth
  law, with the sample's true
  ``mu_kpa = 2 C10 (Table 1 mean) x lognormal(0.05)`` and
  ``eta_pa_s = (6 Pa s for E, 9 for VE) x lognormal(0.10)``; Pc is then that pressure at
  the collapse (the Table 3 draw is replaced). The balance holds until the drawn bubble
  starts to shrink, half a frame after the last growth frame, and the pressure drops
  then (``t_collapse_s``): the movie's collapse time and the log's agree, as the clock
  alignment assumes. (The ``ramp`` log drops at the same moment; until the fix of issue
  11 it dropped half a frame, 2.1 ms, earlier, at the last growth frame.) The pressure
  rises through the growth
  window (the elastic term grows from 0 faster than the viscous one decays), so Pc is
  still the peak just before the collapse, as the pressure stage expects. Both truths are drawn (and written) for
  either model, so the streams of every other draw are the same.

Aspect ratio ``AR = a / b`` (t in the growth window)
-----------------------------------------------------
- E gels, ``"minimum"``: ``AR = AR_min + a_pre (1 - t/t_m)^2`` for ``t <= t_m`` and
  ``AR_min + a_post ((t - t_m)/(T - t_m))^2`` after, with AR(0) ~ U(1.25, 1.35),
  AR_min ~ U(1.03, 1.08), AR(T) ~ U(1.30, 1.50). ``t_m`` is Table 3's "bubble inflection
  time" (normal, mean +/- sd) clipped into [0.25, 0.65] T so that it is observable.
  Truth: ``t_ar_turn_ms = t_m``, ``ar_at_turn = AR_min``.
- VE gels, ``"plateau"``: ``AR = AR_inf + dAR exp(-t/tau_AR)`` with AR(0) ~ U(1.20, 1.30),
  AR_inf ~ U(1.02, 1.05) and ``tau_AR ln 20`` ~ U(0.2, 0.5) T. Truth:
  ``t_ar_turn_ms = tau_AR ln 20`` (95 % of the excess decayed),
  ``ar_at_turn = AR_inf + dAR / 20``.
- The drawn ellipse has exactly that AR and exactly that R_eff = 2A/P (eq. 11):
  ``b = R_eff 2 E(m) / pi``, ``m = 1 - 1/AR^2``, ``a = AR b``.
- Derived truth: ``t_gvg_min_ms = tau ln(5 R1 / (R0 + R1))`` (None when
  ``5 R1 <= R0 + R1``) and ``deborah = tau2 Rdot / R`` at ``t_ar_turn`` from the growth
  law, with tau2 from Table 2 (E 133.1 min, VE 90.4 min).

Geometry and clocks
-------------------
- Field of view 23.04 mm wide: ``um_per_px = 23040 / width_px`` (36 at 640 px).
- Pixel centres at integer coordinates, x right, y down; ``centroid_x_mm = cx_px *
  um_per_px / 1000``. The angle of the major axis is measured from +x towards +y in
  degrees, in [-90, 90): a fixed random angle per sample plus a slow wobble of 1.5-4 deg.
- The bubble centre sits within +/- 1 mm (x) and +/- 0.6 mm (y) of the frame centre; the
  needle enters from the top edge with its tip at the bubble centre.
- ``clipped`` = 1 when the drawn ellipse's bounding box leaves the frame (the truth keeps
  the whole ellipse).
- Movie time ``frame / fps`` (240 fps). Pressure clock: Arduino millis / 1000 from boot;
  ``movie_time = pressure_time - clock_offset_s``; the onset frame is at ``t_onset_s``.
- Motion blur: exposure 1/480 s centred on the frame time; the lens is averaged over
  5-9 sub-exposure states (one per ~1 px of edge travel), or not blurred when the edge
  moves less than 0.25 px during the exposure (negligible next to the 0.7 px PSF).

Scene families beyond the plain demo (:class:`SceneVariant`)
------------------------------------------------------------
All static draws of a variant (roughness phases, lobe phase, interior texture, dust,
occluder place, remnant cracks, speckle seed) come from stream 4 of the sample's
generator, so the older streams, and the plain demo, are unchanged.

- VE demo bubbles are rough by default (``ve_roughness_rms``, 0.6 % RMS of the radius,
  modes 3-20, amplitudes ~ 1/k; the paper's "rough cavity surfaces"); E bubbles are smooth.
- Truth of a non-elliptic outline: A and P are computed exactly on the drawn outline
  (``scene.outline_area_perimeter``) and ``r_eff_mm = 2A/P`` still follows the growth law
  exactly: the underlying ellipse is scaled by the (AR-dependent) ratio of the shaped to
  the plain R_eff. ``major_mm``, ``minor_mm``, ``ar`` and ``angle_deg`` are those of the
  underlying ellipse (so rough ellipse axes are ~0.2 % larger than the plain ones at the
  same R_eff). ``clipped`` uses the drawn outline's extent.
- Penny-shaped crack: ``tip_exponent`` 1 (sharp tips) with a fixed, large ``ar_fixed``.
- Rebound: after ``collapse_frame``, 3 frames without bubble, then ``rebound_frames``
  frames in which the bubble re-grows and collapses again, ``R_eff = f R_peak sin(pi (k +
  1/2) / n)`` (``phase = "rebound"``, detected). The growth window ends at the first
  collapse.
- Flash frames (every ``flash_every``-th frame, the whole frame ``flash_gain`` brighter;
  ``flash`` column in the frame truth), low rim contrast (``rim_level``), static speckle,
  dust (small static discs), an opaque occluder disc on the outline (covering
  ``occlusion`` of the peak outline's angle; in the pre-roll too), no needle, and
  crack-like remnants (dark branched lines of ~0.6 R_peak from the collapse site, in the
  frames after the collapse; truth: no bubble).
- ``um_per_px`` may be given instead of the demo's 23.04 mm field of view (a bubble
  bigger than the frame: a 512x128 strip at a few um/px); the centre offsets stay those
  of the demo in pixels.
"""

from __future__ import annotations

import math
import os
import tempfile
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.special import ellipe

from cavrheo import reference
from cavrheo.cavitation_scales import deborah
from cavrheo.contract import FRAME_COLUMNS
from cavrheo.fracture import fracture_energy_j_m2
from cavrheo.growth import growth_law_mm, growth_velocity_mm_s, gvg_min_ms
from cavrheo.io import write_csv, write_json, write_text
from cavrheo.synth.scene import (
    Disc,
    EllipseState,
    InteriorTexture,
    OutlineShape,
    SceneStyle,
    ellipse_area_perimeter,
    ellipse_bbox_half_extent_px,
    lobed_outline,
    outline_area_perimeter,
    penny_outline,
    remnant_cracks,
    render_frame,
    rough_outline,
    textured_interior,
)
from cavrheo.units import (
    UM_PER_MM,
    kpa_to_pa,
    min_to_s,
    mm_to_m,
    mm_to_um,
    ms_to_s,
    pa_to_kpa,
    s_to_ms,
    um_to_mm,
)

__all__ = [
    "DEMO_SCALE_UM_PER_PX",
    "PRESSURE_MODELS",
    "FPS",
    "SampleTruth",
    "SceneVariant",
    "VE_ROUGHNESS_RMS",
    "aspect_ratio",
    "balance_pressure_kpa",
    "demo_sample_table",
    "ellipse_at",
    "frame_truth_table",
    "gvg_min_time_ms",
    "iter_sample_frames",
    "r_eff_mm",
    "sample_log",
    "sample_record",
    "sample_truth",
    "scene_style",
    "semi_axes_from_r_eff",
    "write_materials",
    "write_movie",
    "write_sample",
    "write_sample_sheet",
]

FPS = 240.0
EXPOSURE_S = 1.0 / 480.0
FOV_WIDTH_UM = 23040.0
NEEDLE_RADIUS_UM = reference.NEEDLE_INNER_RADIUS_UM
NEEDLE_WIDTH_MM = 0.7
GELS = reference.GELS
RATES_UL_MIN = reference.RATES_UL_MIN
BATCHES = (1, 2, 3)

# The paper's tables (cavrheo.reference): Table 4 R0 (mm), R1 (mm), tau (ms); Table 3 Pc
# mean, sd (kPa) and the E-gel inflection time mean, sd (ms); Table 2's slow Prony time
# (min), used for the Deborah number; Table 1 C10 per specimen (kPa); Table 2 Prony g1,
# g2, tau1 (min), tau2 (min).
TABLE4 = reference.TABLE4_GROWTH
TABLE3_PC_KPA = reference.TABLE3_PC_KPA
TABLE3_INFLECTION_MS = reference.TABLE3_INFLECTION_E_MS
YOUNGS_MODULUS_KPA = reference.YOUNGS_MODULUS_KPA
TAU2_MIN = reference.TAU2_MIN
TABLE1_C10_KPA = reference.TABLE1_C10_KPA
TABLE2_PRONY = reference.TABLE2_PRONY
RELAXATION_STRAIN = reference.RELAXATION_STRAIN
# Balance demo: true shear modulus 2 C10 (Table 1 mean) and viscosity per gel, with the
# sample-to-sample lognormal spreads; geometry of the balance (module docstring).
BALANCE_MU_KPA = {gel: 2.0 * float(np.mean(c)) for gel, c in TABLE1_C10_KPA.items()}
BALANCE_ETA_PA_S = {"E": 6.0, "VE": 9.0}
BALANCE_SPREAD = (0.05, 0.10)
BALANCE_OUTER_RADIUS_MM = 7.0
BALANCE_SURFACE_TENSION_N_M = 0.072
BALANCE_DENSITY_KG_M3 = 1000.0
PRESSURE_MODELS = ("ramp", "balance")

_AR_KINDS = {"E": "minimum", "VE": "plateau"}
# Default boundary roughness of VE bubbles, RMS fraction of the radius (config demo.ve_roughness_rms).
VE_ROUGHNESS_RMS = 0.006
N_REBOUND_GAP = 3


@dataclass(frozen=True)
class SceneVariant:
    """Scene families the plain demo does not make; every default is off.

    Lengths relative to the radius unless named. See the module docstring.
    """

    roughness_rms: float = 0.0  # boundary roughness, RMS fraction of the radius
    roughness_modes: tuple[int, int] = (3, 20)  # Fourier modes of the roughness
    lobes: int = 0  # number of lobes (0 = none)
    lobe_amplitude: float = 0.0  # relative radial amplitude of the lobes
    tip_exponent: float = 0.5  # 0.5 ellipse; 1 penny crack edge-on (sharp tips)
    ar_fixed: float = 0.0  # > 0: this constant AR instead of the gel's AR law
    n_cracks: int = 0  # crack lines inside the bubble
    n_specks: int = 0  # bright specks inside the bubble
    occlusion: float = 0.0  # fraction of the peak outline's angle behind an opaque disc
    rebound_fraction: float = 0.0  # rebound peak R_eff / growth peak R_eff (0 = none)
    rebound_frames: int = 8  # frames of the rebound
    flash_every: int = 0  # every n-th frame is a flash frame (0 = none)
    flash_gain: float = 1.3  # brightness of a flash frame
    rim_level: float | None = None  # rim transmission (None: SceneStyle's 0.32)
    centre_level: float | None = None  # centre transmission (None: SceneStyle's 0.95)
    speckle_contrast: float = 0.0  # static speckle, relative sd
    n_dust: int = 0  # static dust specks (small dark discs)
    n_remnants: int = 0  # crack-like branches left after the collapse
    needle: bool = True  # draw the needle

    def __post_init__(self) -> None:
        if not 0 <= self.roughness_rms <= 0.05:
            raise ValueError(f"roughness_rms must be in [0, 0.05], got {self.roughness_rms}")
        if not 0 <= self.occlusion < 0.5:
            raise ValueError(f"occlusion must be in [0, 0.5), got {self.occlusion}")
        if not 0 <= self.rebound_fraction < 1 or self.rebound_frames < 1:
            raise ValueError("need 0 <= rebound_fraction < 1 and rebound_frames >= 1")
        if self.ar_fixed and self.ar_fixed < 1:
            raise ValueError(f"ar_fixed must be 0 or >= 1, got {self.ar_fixed}")


def DEMO_SCALE_UM_PER_PX(width_px: int) -> float:  # noqa: N802 (name fixed by DESIGN.md)
    """Image scale of the demo at a frame width: 23.04 mm field of view, um per px."""
    if width_px <= 0:
        raise ValueError(f"width_px must be > 0, got {width_px}")
    return FOV_WIDTH_UM / width_px


@dataclass(frozen=True)
class SampleTruth:
    """Everything that defines one synthetic sample (lengths mm, times s unless named).

    Growth time ``t`` (s) is 0 at ``onset_frame``. See the module docstring for the laws.
    AR parameters: ``ar_start`` = AR(0); ``ar_floor`` = AR_min (E) or AR_inf (VE);
    ``ar_end`` = AR(T) (E; NaN for VE); ``ar_time_ms`` = t_m (E) or tau_AR (VE).
    ``n_growth``, ``n_shrink``, ``n_pre``, ``n_post`` are frame counts; ``cx_px``,
    ``cy_px`` the bubble centre and needle tip; ``angle0_deg`` plus a sine wobble of
    ``wobble_amp_deg``, period ``wobble_period_s``, phase ``wobble_phase_rad``.
    """

    sample: str
    gel: str
    batch: int
    rate_ul_min: float
    seed: int
    width_px: int
    height_px: int
    um_per_px: float
    fps: float
    r0_mm: float
    r1_mm: float
    tau_ms: float
    pc_kpa: float
    t_init_s: float
    t_start_s: float
    sample_rate_hz: float
    n_pre: int
    n_growth: int
    n_shrink: int
    n_post: int
    ar_turn_kind: str
    ar_start: float
    ar_floor: float
    ar_end: float
    ar_time_ms: float
    angle0_deg: float
    wobble_amp_deg: float
    wobble_period_s: float
    wobble_phase_rad: float
    cx_px: float
    cy_px: float
    variant: SceneVariant = field(default_factory=SceneVariant)
    pressure_model: str = "ramp"
    mu_kpa: float = math.nan
    eta_pa_s: float = math.nan

    @property
    def onset_frame(self) -> int:
        """First frame with the bubble (growth time 0)."""
        return self.n_pre

    @property
    def peak_frame(self) -> int:
        """Last growth frame (growth time T); the pressure peaks half a frame later."""
        return self.n_pre + self.n_growth

    @property
    def collapse_frame(self) -> int:
        """First frame after the collapse in which the bubble is gone."""
        return self.n_pre + self.n_growth + self.n_shrink + 1

    @property
    def rebound_start_frame(self) -> int | None:
        """First frame of the rebound (None without one)."""
        if not self.variant.rebound_fraction:
            return None
        return self.collapse_frame + N_REBOUND_GAP

    @property
    def n_frames(self) -> int:
        """Frames in the movie."""
        extra = N_REBOUND_GAP + self.variant.rebound_frames if self.variant.rebound_fraction else 0
        return self.collapse_frame + extra + self.n_post

    @property
    def growth_window_s(self) -> float:
        """T, growth time of the last growth frame (the pressure peak), s."""
        return self.n_growth / self.fps

    @property
    def t_onset_s(self) -> float:
        """Cavitation onset on the pressure clock, s."""
        return self.t_start_s + self.t_init_s

    @property
    def t_collapse_s(self) -> float:
        """Pressure peak on the pressure clock, s: half a frame after the peak frame,
        when the drawn bubble starts to shrink (both pressure models)."""
        return self.t_onset_s + self.growth_window_s + 0.5 / self.fps

    @property
    def clock_offset_s(self) -> float:
        """``movie_time = pressure_time - clock_offset_s``."""
        return self.t_onset_s - self.onset_frame / self.fps

    @property
    def gc_j_m2(self) -> float:
        """LEFM fracture energy, eq. 10: ``3 Pc^2 r / (pi E)``, J/m^2."""
        return fracture_energy_j_m2(
            self.pc_kpa,
            needle_radius_um=NEEDLE_RADIUS_UM,
            youngs_modulus_kpa=YOUNGS_MODULUS_KPA[self.gel],
        )

    @property
    def t_ar_turn_ms(self) -> float:
        """AR turn: t_m (minimum) or tau_AR ln 20 (plateau), ms from onset."""
        if self.ar_turn_kind == "minimum":
            return self.ar_time_ms
        return self.ar_time_ms * math.log(20.0)

    @property
    def ar_at_turn(self) -> float:
        """AR at the turn: AR_min, or AR_inf + dAR / 20."""
        if self.ar_turn_kind == "minimum":
            return self.ar_floor
        return self.ar_floor + (self.ar_start - self.ar_floor) / 20.0

    @property
    def t_gvg_min_ms(self) -> float | None:
        """GVG minimum of the drawn growth law, ms (None: before t = 0)."""
        return gvg_min_time_ms(self.r0_mm, self.r1_mm, self.tau_ms)

    @property
    def deborah(self) -> float:
        """``tau2 Rdot / R`` at the AR turn, from the growth law (dimensionless)."""
        law = (ms_to_s(self.t_ar_turn_ms), self.r0_mm, self.r1_mm, self.tau_ms)
        return deborah(
            min_to_s(TAU2_MIN[self.gel]), growth_law_mm(*law), growth_velocity_mm_s(*law)
        )


def gvg_min_time_ms(r0_mm: float, r1_mm: float, tau_ms: float) -> float | None:
    """Time of the GVG minimum of the growth law, ``tau ln(5 R1 / (R0 + R1))``, ms.

    GVG = R R'' + 1.5 R'^2 (the inertial side of eq. 14) with eq. 12 has its minimum there;
    None when ``5 R1 <= R0 + R1`` (the minimum would lie before t = 0).
    """
    t_ms = gvg_min_ms(r0_mm, r1_mm, tau_ms)
    return None if math.isnan(t_ms) else t_ms


def semi_axes_from_r_eff(r_eff: np.ndarray, ar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes (a, b) of the ellipse with effective radius ``2A/P = r_eff`` and ``a/b = ar``.

    ``2A/P = 2 pi a b / (4 a E(m)) = pi b / (2 E(m))``, ``m = 1 - 1/ar^2``, so
    ``b = 2 E(m) r_eff / pi``; same unit as ``r_eff``.
    """
    r_eff = np.asarray(r_eff, dtype=float)
    ar = np.asarray(ar, dtype=float)
    if np.any(ar < 1):
        raise ValueError("aspect ratio must be >= 1")
    b = 2.0 * ellipe(1.0 - 1.0 / ar**2) * r_eff / math.pi
    return ar * b, b


def _rng(seed: int, sample: str, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(sample.encode()), stream])


def sample_truth(
    sample: str,
    gel: str,
    batch: int,
    rate_ul_min: float,
    *,
    seed: int,
    width_px: int = 640,
    height_px: int = 360,
    ve_roughness_rms: float = VE_ROUGHNESS_RMS,
    variant: SceneVariant | None = None,
    um_per_px: float | None = None,
    pressure_model: str = "ramp",
) -> SampleTruth:
    """Draw the truth of one sample, deterministically from ``(seed, sample)``.

    Parameters
    ----------
    sample : str
        Sample id (seeds the draws).
    gel : {"E", "VE"}
    batch : int
    rate_ul_min : float
        One of Table 3/4's rates, ul/min.
    seed : int
        Dataset seed.
    width_px, height_px : int
        Frame size, px (even: the movie is yuv420p); the scale follows from the width.
    ve_roughness_rms : float
        Boundary roughness of VE bubbles (RMS fraction of the radius) when ``variant`` is
        None; E bubbles are smooth.
    variant : SceneVariant, optional
        Scene family; None gives the demo (VE rough, nothing else).
    um_per_px : float, optional
        Image scale instead of the demo's 23.04 mm field of view.
    pressure_model : {"ramp", "balance"}
        How the pressure log is drawn (module docstring); ``balance`` replaces Pc.

    Returns
    -------
    SampleTruth
    """
    rate = _checked_rate(gel, rate_ul_min, width_px, height_px, pressure_model)
    rng = _rng(seed, sample, 0)
    # The draws keep their order (each step draws from the same generator in turn).
    growth = _draw_growth(rng, gel, rate)
    shape = _draw_aspect_ratio(rng, gel, rate, s_to_ms(growth["n_growth"] / FPS))
    if variant is None:
        variant = SceneVariant(roughness_rms=float(ve_roughness_rms) if gel == "VE" else 0.0)
    px_per_mm = UM_PER_MM / DEMO_SCALE_UM_PER_PX(width_px)  # centre offsets: the demo's, in px
    um_per_px = DEMO_SCALE_UM_PER_PX(width_px) if um_per_px is None else float(um_per_px)
    if not um_per_px > 0:
        raise ValueError(f"um_per_px must be > 0, got {um_per_px}")
    truth = SampleTruth(
        sample=sample,
        gel=gel,
        batch=int(batch),
        rate_ul_min=float(rate),
        seed=int(seed),
        width_px=int(width_px),
        height_px=int(height_px),
        um_per_px=um_per_px,
        fps=FPS,
        **growth,
        **shape,
        **_draw_pose(rng, width_px, height_px, px_per_mm),
        variant=variant,
    )
    return _with_balance(truth, rng, pressure_model)


def _checked_rate(gel: str, rate_ul_min: float, width_px: int, height_px: int, model: str) -> int:
    """The tabulated rate of a valid request (ValueError naming the bad argument)."""
    if model not in PRESSURE_MODELS:
        raise ValueError(f"pressure_model must be one of {PRESSURE_MODELS}, got {model!r}")
    if gel not in TABLE4:
        raise ValueError(f"gel must be one of {tuple(TABLE4)}, got {gel!r}")
    rate = int(round(float(rate_ul_min)))
    if rate != rate_ul_min or rate not in TABLE4[gel]:
        raise ValueError(f"rate_ul_min must be one of {tuple(TABLE4[gel])}, got {rate_ul_min}")
    if width_px < 16 or height_px < 16 or width_px % 2 or height_px % 2:
        raise ValueError(f"frame size must be even and >= 16 px, got {width_px} x {height_px}")
    return rate


def _draw_growth(rng: np.random.Generator, gel: str, rate: int) -> dict[str, Any]:
    """Growth law (Table 4, 5 % log-normal), Pc (Table 3, clipped at 2 sd), the clocks and
    the frame counts."""
    r0, r1, tau = (v * math.exp(rng.normal(0.0, 0.05)) for v in TABLE4[gel][rate])
    pc_mean, pc_sd = TABLE3_PC_KPA[gel][rate]
    pc = pc_mean + pc_sd * float(np.clip(rng.normal(), -2.0, 2.0))
    return {
        "r0_mm": r0,
        "r1_mm": r1,
        "tau_ms": tau,
        "pc_kpa": pc,
        "t_init_s": 4000.0 / rate * rng.uniform(0.9, 1.1),
        "t_start_s": rng.uniform(1.0, 2.0),
        "sample_rate_hz": float(rng.choice([100, 200, 500, 1000])),
        "n_growth": int(round(ms_to_s(max(4.0 * tau, 100.0)) * FPS)),
        "n_pre": int(rng.integers(20, 41)),
        "n_shrink": int(rng.integers(1, 3)),
        "n_post": int(rng.integers(10, 21)),
    }


def _draw_aspect_ratio(
    rng: np.random.Generator, gel: str, rate: int, window_ms: float
) -> dict[str, Any]:
    """AR path: a minimum at t_m (Table 3's inflection times) or a plateau."""
    kind = _AR_KINDS[gel]
    if kind == "minimum":
        ar_start = rng.uniform(1.25, 1.35)
        ar_floor = rng.uniform(1.03, 1.08)
        ar_end = rng.uniform(1.30, 1.50)
        m_mean, m_sd = TABLE3_INFLECTION_MS[rate]
        ar_time_ms = float(np.clip(rng.normal(m_mean, m_sd), 0.25 * window_ms, 0.65 * window_ms))
    else:
        ar_start = rng.uniform(1.20, 1.30)
        ar_floor = rng.uniform(1.02, 1.05)
        ar_end = math.nan
        ar_time_ms = rng.uniform(0.2, 0.5) * window_ms / math.log(20.0)
    return {
        "ar_turn_kind": kind,
        "ar_start": ar_start,
        "ar_floor": ar_floor,
        "ar_end": ar_end,
        "ar_time_ms": ar_time_ms,
    }


def _draw_pose(
    rng: np.random.Generator, width_px: int, height_px: int, px_per_mm: float
) -> dict[str, float]:
    """Major-axis angle and its wobble, and the centre near the middle of the frame."""
    return {
        "angle0_deg": rng.uniform(-90.0, 90.0),
        "wobble_amp_deg": rng.uniform(1.5, 4.0),
        "wobble_period_s": rng.uniform(0.3, 0.8),
        "wobble_phase_rad": rng.uniform(0.0, 2.0 * math.pi),
        "cx_px": (width_px - 1) / 2 + rng.uniform(-1.0, 1.0) * px_per_mm,
        "cy_px": (height_px - 1) / 2 + rng.uniform(-0.6, 0.6) * px_per_mm,
    }


def _with_balance(truth: SampleTruth, rng: np.random.Generator, model: str) -> SampleTruth:
    """The balance demo's mu and eta; with ``model == "balance"`` Pc is the balance
    pressure at the drop."""
    # Drawn last, so every earlier draw is the same as before the balance demo existed.
    mu = BALANCE_MU_KPA[truth.gel] * math.exp(rng.normal(0.0, BALANCE_SPREAD[0]))
    eta = BALANCE_ETA_PA_S[truth.gel] * math.exp(rng.normal(0.0, BALANCE_SPREAD[1]))
    truth = replace(truth, pressure_model=model, mu_kpa=mu, eta_pa_s=eta)
    if model == "balance":
        t_drop = truth.t_collapse_s - truth.t_onset_s
        truth = replace(truth, pc_kpa=float(balance_pressure_kpa(truth, t_drop)))
    return truth


def balance_pressure_kpa(truth: SampleTruth, t_s):
    """Gauge pressure of the balance demo at growth time ``t_s`` (kPa), from the drawn
    growth law and the sample's true mu and eta (module docstring)."""
    from cavrheo.rheometry import BalanceSetup, balance_pressure_pa

    t = np.asarray(t_s, dtype=float)
    tau = ms_to_s(truth.tau_ms)
    u = np.exp(-t / tau)
    r = mm_to_m(truth.r0_mm + truth.r1_mm * (1.0 - u))
    v = mm_to_m(truth.r1_mm / tau * u)
    a = mm_to_m(-truth.r1_mm / tau**2 * u)
    setup = BalanceSetup(
        reference_radius_m=mm_to_m(truth.r0_mm),
        outer_radius_m=mm_to_m(BALANCE_OUTER_RADIUS_MM),
        surface_tension_n_m=BALANCE_SURFACE_TENSION_N_M,
        density_kg_m3=BALANCE_DENSITY_KG_M3,
    )
    return pa_to_kpa(
        balance_pressure_pa(
            r, v, a, mu_pa=kpa_to_pa(truth.mu_kpa), eta_pa_s=truth.eta_pa_s, setup=setup
        )
    )


def r_eff_mm(truth: SampleTruth, t_s: np.ndarray) -> np.ndarray:
    """Drawn effective radius at growth time ``t_s``, mm (growth law, then the collapse).

    Before t = 0 this extrapolates the growth law (only sub-exposure states of the onset
    frame ask for it); after the collapse it is 0.
    """
    t = np.asarray(t_s, dtype=float)
    tau_s = ms_to_s(truth.tau_ms)
    grow = truth.r0_mm + truth.r1_mm * (1.0 - np.exp(-t / tau_s))
    big_t = truth.growth_window_s
    r_peak = truth.r0_mm + truth.r1_mm * (1.0 - math.exp(-big_t / tau_s))
    shrink_start = big_t + 0.5 / truth.fps
    frac = (t - shrink_start) * truth.fps / truth.n_shrink
    shrink = r_peak * np.clip(1.0 - frac, 0.0, 1.0)
    return np.where(t <= shrink_start, grow, shrink)


def aspect_ratio(truth: SampleTruth, t_s: np.ndarray) -> np.ndarray:
    """Drawn aspect ratio a/b at growth time ``t_s`` (held at its ends outside [0, T])."""
    big_t = truth.growth_window_s
    t = np.clip(np.asarray(t_s, dtype=float), 0.0, big_t)
    if truth.variant.ar_fixed:
        return np.full_like(t, truth.variant.ar_fixed)
    tm = ms_to_s(truth.ar_time_ms)
    if truth.ar_turn_kind == "minimum":
        pre = truth.ar_floor + (truth.ar_start - truth.ar_floor) * (1.0 - t / tm) ** 2
        post = truth.ar_floor + (truth.ar_end - truth.ar_floor) * ((t - tm) / (big_t - tm)) ** 2
        return np.where(t <= tm, pre, post)
    return truth.ar_floor + (truth.ar_start - truth.ar_floor) * np.exp(-t / tm)


def _angle_deg(truth: SampleTruth, t_s: float) -> float:
    wobble = truth.wobble_amp_deg * math.sin(
        2.0 * math.pi * t_s / truth.wobble_period_s + truth.wobble_phase_rad
    )
    return (truth.angle0_deg + wobble + 90.0) % 180.0 - 90.0


@dataclass(frozen=True)
class _Features:
    """Static draws of a sample's variant (stream 4)."""

    shape: OutlineShape | None
    interior: InteriorTexture | None
    marks: tuple  # static discs (dust, occluder), in every frame
    remnants: tuple  # lines drawn from the collapse frame on
    speckle_seed: int


@lru_cache(maxsize=64)
def _features(truth: SampleTruth) -> _Features:
    v = truth.variant
    rng = _rng(truth.seed, truth.sample, 4)
    shape = None
    if v.tip_exponent != 0.5:
        shape = penny_outline(v.tip_exponent)
    if v.lobes and v.lobe_amplitude:
        shape = lobed_outline(
            v.lobes, v.lobe_amplitude, phase_rad=rng.uniform(0, 2 * math.pi), base=shape
        )
    if v.roughness_rms:
        shape = rough_outline(v.roughness_rms, rng, modes=v.roughness_modes, base=shape)
    interior = None
    if v.n_cracks or v.n_specks:
        interior = textured_interior(rng, n_cracks=v.n_cracks, n_specks=v.n_specks)
    px_per_mm = UM_PER_MM / truth.um_per_px
    big_t = truth.growth_window_s
    r_peak_px = float(r_eff_mm(truth, big_t)) * px_per_mm
    marks: list = []
    for _ in range(v.n_dust):
        marks.append(
            Disc(
                rng.uniform(0, truth.width_px - 1),
                rng.uniform(0, truth.height_px - 1),
                rng.uniform(0.5, 3.0),
                rng.uniform(0.3, 0.8),
            )
        )
    if v.occlusion:
        # A disc centred on the peak outline covers 2 asin(r / 2R) / pi of its angle.
        theta = rng.uniform(0, 2 * math.pi)
        r = 2.0 * r_peak_px * math.sin(math.pi * v.occlusion / 2.0)
        marks.append(
            Disc(
                truth.cx_px + r_peak_px * math.cos(theta),
                truth.cy_px + r_peak_px * math.sin(theta),
                r,
                0.15,
            )
        )
    remnants = ()
    if v.n_remnants:
        remnants = remnant_cracks(
            rng, (truth.cx_px, truth.cy_px), 0.6 * r_peak_px, n_branches=v.n_remnants
        )
    return _Features(shape, interior, tuple(marks), remnants, int(rng.integers(0, 2**31)))


@lru_cache(maxsize=4096)
def _shape_r_eff_ratio(ar: float, shape: OutlineShape) -> float:
    """R_eff of the shaped outline over that of its ellipse (b = 1, a = ar)."""
    area, perim = outline_area_perimeter(ar, 1.0, shape)
    area_e, perim_e = ellipse_area_perimeter(ar, 1.0)
    return (area / perim) / (area_e / perim_e)


def _state(truth: SampleTruth, r_mm: float, ar: float, angle_deg: float) -> EllipseState:
    """The drawn bubble with effective radius ``r_mm`` (2A/P of the drawn outline)."""
    feat = _features(truth)
    if feat.shape is not None:
        r_mm = r_mm / _shape_r_eff_ratio(float(ar), feat.shape)
    a_mm, b_mm = semi_axes_from_r_eff(r_mm, ar)
    px_per_mm = UM_PER_MM / truth.um_per_px
    return EllipseState(
        truth.cx_px,
        truth.cy_px,
        float(a_mm) * px_per_mm,
        float(b_mm) * px_per_mm,
        angle_deg,
        shape=feat.shape,
        interior=feat.interior,
    )


def ellipse_at(truth: SampleTruth, t_s: float) -> EllipseState | None:
    """The drawn bubble (px) at growth time ``t_s``; None when there is no bubble.

    Its 2A/P (on the drawn outline, rough or not) is ``r_eff_mm(truth, t_s)``.
    """
    r = float(r_eff_mm(truth, t_s))
    if r <= 0.0:
        return None
    return _state(truth, r, float(aspect_ratio(truth, t_s)), _angle_deg(truth, t_s))


def _rebound_r_eff_mm(truth: SampleTruth, frame: int) -> float:
    """R_eff of the rebound bubble in ``frame``, mm (0 outside the rebound)."""
    start = truth.rebound_start_frame
    n = truth.variant.rebound_frames
    if start is None or not start <= frame < start + n:
        return 0.0
    r_peak = float(r_eff_mm(truth, truth.growth_window_s))
    return truth.variant.rebound_fraction * r_peak * math.sin(math.pi * (frame - start + 0.5) / n)


def _frame_state(truth: SampleTruth, frame: int) -> EllipseState | None:
    """The drawn bubble in ``frame`` (growth, collapse or rebound), None without bubble."""
    t = (frame - truth.onset_frame) / truth.fps
    if _has_bubble(truth, frame):
        return ellipse_at(truth, t)
    r = _rebound_r_eff_mm(truth, frame)
    if r <= 0.0:
        return None
    big_t = truth.growth_window_s
    return _state(truth, r, float(aspect_ratio(truth, big_t)), _angle_deg(truth, t))


def _has_bubble(truth: SampleTruth, frame: int) -> bool:
    return truth.onset_frame <= frame < truth.collapse_frame


def _is_flash(truth: SampleTruth, frame: int) -> bool:
    k = truth.variant.flash_every
    return bool(k) and frame % k == k - 1


def _blur_states(truth: SampleTruth, t_s: float, state: EllipseState) -> list[EllipseState]:
    """Sub-exposure states around ``t_s`` (``t_s`` itself excluded), from the edge travel.

    The states are ``state`` scaled by ``R_eff(t_k) / R_eff(t_s)`` (the renderer's fast
    path). Within one 1/480 s exposure the aspect ratio changes by at most ~4 % (steepest
    E-gel AR branches) and the angle by < 0.2 deg, i.e. the ends of the major axis move by
    < 0.3 px more than the scaling gives at the demo scale; the edge travel from growth
    (up to ~8 px) is what blurs the outline.
    """
    offsets_all = np.array([-0.5, 0.5]) * EXPOSURE_S
    r_now = float(r_eff_mm(truth, t_s))
    r_ends = r_eff_mm(truth, t_s + offsets_all)
    # The semi-major axis travels furthest: the change of R_eff scaled by a / R_eff.
    travel_px = float(np.max(np.abs(r_ends - r_now))) * 2.0 * state.a_px / r_now
    if travel_px < 0.25:
        return []
    n_sub = int(min(9, max(5, 2 * math.ceil(travel_px / 2.0) + 1)))
    offsets = ((np.arange(n_sub) + 0.5) / n_sub - 0.5) * EXPOSURE_S
    offsets = np.delete(offsets, n_sub // 2)
    scales = r_eff_mm(truth, t_s + offsets) / r_now
    return [replace(state, a_px=state.a_px * k, b_px=state.b_px * k) for k in scales if k > 0]


def _clipped(truth: SampleTruth, st: EllipseState) -> int:
    """1 when the drawn outline leaves the frame (past the outer pixel edges)."""
    if st.shape is None or st.shape.is_ellipse:
        hx, hy = ellipse_bbox_half_extent_px(st)
        x0, x1, y0, y1 = st.cx_px - hx, st.cx_px + hx, st.cy_px - hy, st.cy_px + hy
    else:
        u, v, _, _ = st.shape.curve(st.a_px, st.b_px, np.linspace(0, 2 * math.pi, 2048))
        t = math.radians(st.angle_deg)
        x = st.cx_px + u * math.cos(t) - v * math.sin(t)
        y = st.cy_px + u * math.sin(t) + v * math.cos(t)
        x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    return int(x0 < -0.5 or x1 > truth.width_px - 0.5 or y0 < -0.5 or y1 > truth.height_px - 0.5)


def frame_truth_table(truth: SampleTruth) -> pd.DataFrame:
    """Per-frame truth in the contract frame columns plus ``clipped`` and ``phase``.

    Columns: frame, time_s (= frame / fps), detected (0/1), area_mm2, perimeter_mm,
    r_eff_mm (= 2A/P of the drawn outline), major_mm, minor_mm (full axes of the
    underlying ellipse), ar, angle_deg, centroid_x_mm, centroid_y_mm, clipped (0/1), phase
    (``pre``, ``growth`` = onset ... peak frame, ``collapse`` = the shrinking frames,
    ``rebound``, ``post``), and ``flash`` (0/1) when the variant has flash frames. Frames
    without bubble have empty (NaN) measures.
    """
    n = truth.n_frames
    frames = np.arange(n)
    mm_per_px = um_to_mm(truth.um_per_px)
    # The measures of the contract's frame columns (after frame, time_s, detected).
    cols = {k: np.full(n, np.nan) for k in FRAME_COLUMNS[3:]}
    detected = np.zeros(n, dtype=int)
    clipped = np.zeros(n, dtype=int)
    for f in frames:
        st = _frame_state(truth, int(f))
        if st is None:
            continue
        a_mm, b_mm = st.a_px * mm_per_px, st.b_px * mm_per_px
        area, perim = outline_area_perimeter(a_mm, b_mm, st.shape)
        detected[f] = 1
        cols["area_mm2"][f] = area
        cols["perimeter_mm"][f] = perim
        cols["r_eff_mm"][f] = 2.0 * area / perim
        cols["major_mm"][f] = 2.0 * a_mm
        cols["minor_mm"][f] = 2.0 * b_mm
        cols["ar"][f] = a_mm / b_mm
        cols["angle_deg"][f] = st.angle_deg
        cols["centroid_x_mm"][f] = st.cx_px * mm_per_px
        cols["centroid_y_mm"][f] = st.cy_px * mm_per_px
        clipped[f] = _clipped(truth, st)
    table = pd.DataFrame({"frame": frames, "time_s": frames / truth.fps, "detected": detected})
    for k, v in cols.items():
        table[k] = v
    table["clipped"] = clipped
    phase = np.full(n, "post", dtype=object)
    phase[: truth.onset_frame] = "pre"
    phase[truth.onset_frame : truth.peak_frame + 1] = "growth"
    phase[truth.peak_frame + 1 : truth.collapse_frame] = "collapse"
    start = truth.rebound_start_frame
    if start is not None:
        phase[start : start + truth.variant.rebound_frames] = "rebound"
    table["phase"] = phase
    if truth.variant.flash_every:
        table["flash"] = [int(_is_flash(truth, int(f))) for f in frames]
    return table


def scene_style(truth: SampleTruth) -> SceneStyle:
    """The demo's scene look at this sample's scale (needle 0.7 mm wide), with the
    variant's rim/centre levels and speckle."""
    v = truth.variant
    extra: dict[str, Any] = {}
    if v.rim_level is not None:
        extra["rim_level"] = v.rim_level
    if v.centre_level is not None:
        extra["centre_level"] = v.centre_level
    if v.speckle_contrast:
        extra["speckle_contrast"] = v.speckle_contrast
        extra["speckle_seed"] = _features(truth).speckle_seed
    return SceneStyle(needle_width_px=mm_to_um(NEEDLE_WIDTH_MM) / truth.um_per_px, **extra)


def iter_sample_frames(
    truth: SampleTruth, *, style: SceneStyle | None = None, noise: bool = True
) -> Iterator[np.ndarray]:
    """Render the movie of a sample frame by frame (uint8, height x width).

    Sensor noise comes from stream 1 of the sample's generator, so the frames are a
    deterministic function of the truth; ``noise=False`` renders them noise-free.
    """
    style = style or scene_style(truth)
    rng = _rng(truth.seed, truth.sample, 1) if noise else None
    tip = (truth.cx_px, truth.cy_px) if truth.variant.needle else None
    feat = _features(truth)
    for f in range(truth.n_frames):
        t = (f - truth.onset_frame) / truth.fps
        state = _frame_state(truth, f)
        blur = _blur_states(truth, t, state) if state is not None and _has_bubble(truth, f) else []
        marks = feat.marks + (feat.remnants if f >= truth.collapse_frame else ())
        yield render_frame(
            truth.height_px,
            truth.width_px,
            state,
            style=style,
            time_s=f / truth.fps,
            needle_tip_xy_px=tip,
            blur_states=blur,
            rng=rng,
            marks=marks,
            gain=truth.variant.flash_gain if _is_flash(truth, f) else 1.0,
        )


def sample_record(truth: SampleTruth) -> dict[str, Any]:
    """Per-sample truth in the contract's column names plus the extras of the demo."""
    rec: dict[str, Any] = {
        "sample": truth.sample,
        "gel": truth.gel,
        "batch": truth.batch,
        "rate_ul_min": truth.rate_ul_min,
        "pc_kpa": truth.pc_kpa,
        "gc_j_m2": truth.gc_j_m2,
        "t_init_s": truth.t_init_s,
        "r0_mm": truth.r0_mm,
        "r1_mm": truth.r1_mm,
        "tau_ms": truth.tau_ms,
        "t_ar_turn_ms": truth.t_ar_turn_ms,
        "ar_turn_kind": truth.ar_turn_kind,
        "ar_at_turn": truth.ar_at_turn,
        "t_gvg_min_ms": truth.t_gvg_min_ms,
        "deborah": truth.deborah,
        "onset_frame": truth.onset_frame,
        "peak_frame": truth.peak_frame,
        "collapse_frame": truth.collapse_frame,
        "n_shrink_frames": truth.n_shrink,
        "n_frames": truth.n_frames,
        "fps": truth.fps,
        "um_per_px": truth.um_per_px,
        "clock_offset_s": truth.clock_offset_s,
        "t_start_s": truth.t_start_s,
        "t_onset_s": truth.t_onset_s,
        "t_collapse_s": truth.t_collapse_s,
        "sample_rate_hz": truth.sample_rate_hz,
        "growth_window_ms": s_to_ms(truth.growth_window_s),
        "youngs_modulus_kpa": YOUNGS_MODULUS_KPA[truth.gel],
        "needle_radius_um": NEEDLE_RADIUS_UM,
        "tau2_s": min_to_s(TAU2_MIN[truth.gel]),
        "pressure_model": truth.pressure_model,
        "mu_kpa": truth.mu_kpa,
        "eta_pa_s": truth.eta_pa_s,
        "balance_reference": "growth_r0",
        "balance_outer_radius_mm": BALANCE_OUTER_RADIUS_MM,
    }
    rec["params"] = asdict(truth)
    return rec


def demo_grid(seeds: int):
    """(seed, sample, gel, batch, rate_ul_min) of every demo sample for seeds 0..seeds-1, in
    the order of :func:`demo_sample_table` (gel, then rate, then batch)."""
    for seed in range(seeds):
        for gel in GELS:
            for rate in RATES_UL_MIN:
                for batch in BATCHES:
                    yield seed, f"{gel}_{rate:04d}_b{batch}", gel, batch, rate


def demo_sample_table(
    *,
    gels: tuple[str, ...] = GELS,
    rates_ul_min: tuple[int, ...] = RATES_UL_MIN,
    batches: tuple[int, ...] = BATCHES,
    width_px: int = 640,
) -> pd.DataFrame:
    """Rows of the demo's samples.tsv (contract columns, fps and um_per_px filled)."""
    rows = []
    for gel in gels:
        if gel not in TABLE4:
            raise ValueError(f"gel must be one of {tuple(TABLE4)}, got {gel!r}")
        for rate in rates_ul_min:
            if rate not in TABLE4[gel]:
                raise ValueError(f"rate {rate} ul/min is not in Table 4 {tuple(TABLE4[gel])}")
            for batch in batches:
                sample = f"{gel}_{int(rate):04d}_b{batch}"
                rows.append(
                    {
                        "sample": sample,
                        "gel": gel,
                        "batch": batch,
                        "rate_ul_min": int(rate),
                        "movie": f"movies/{sample}.mp4",
                        "pressure": f"pressure/{sample}.txt",
                        "fps": FPS,
                        "um_per_px": DEMO_SCALE_UM_PER_PX(width_px),
                    }
                )
    return pd.DataFrame(rows)


def write_movie(
    path: str | Path,
    frames: Iterator[np.ndarray],
    *,
    width_px: int,
    height_px: int,
    n_frames: int,
    fps: float = FPS,
    codec: str = "libx264",
    crf: int = 16,
    bitrate: str | None = None,
) -> None:
    """Stream frames into an mp4 (gray in, yuv420p out) atomically and check its length.

    The frames are encoded as they come (the movie is never held in memory), into a
    temporary file in the same folder, decoded back with PyAV and moved into place only if
    exactly ``n_frames`` frames of the right size come back. ``bitrate`` (e.g. ``"64M"``,
    a phone-like constant rate) replaces the constant-quality ``crf`` when given.
    """
    import av
    import imageio_ffmpeg

    if codec not in ("libx264", "libx265"):
        raise ValueError(f"codec must be 'libx264' or 'libx265', got {codec!r}")
    if not 0 <= crf <= 51:
        raise ValueError(f"crf must be in 0..51, got {crf}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".mp4", dir=path.parent)
    os.close(fd)
    # veryfast: 2.5x faster than the default at CRF 16 for ~15 % larger files.
    if bitrate is None:
        out_params = ["-crf", str(int(crf)), "-preset", "veryfast"]
    else:
        out_params = ["-b:v", bitrate, "-maxrate", bitrate, "-bufsize", bitrate]
        out_params += ["-preset", "veryfast"]
    if codec == "libx265":
        out_params += ["-x265-params", "log-level=error", "-tag:v", "hvc1"]
    # The frames are rendered in linear light: declared (color_trc), so that the
    # segmenter's transfer `auto` reads the truth (cavrheo.transfer); the grey levels
    # are unchanged (ffmpeg's full-to-limited luma as before).
    out_params += ["-vf", "setparams=color_trc=linear"]
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp,
            (width_px, height_px),
            pix_fmt_in="gray",
            pix_fmt_out="yuv420p",
            fps=fps,
            codec=codec,
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=out_params,
        )
        writer.send(None)
        try:
            for frame in frames:
                if frame.shape != (height_px, width_px) or frame.dtype != np.uint8:
                    raise ValueError(
                        f"{path}: frame {frame.shape} {frame.dtype}, expected "
                        f"({height_px}, {width_px}) uint8"
                    )
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()
        with av.open(tmp) as container:
            stream = container.streams.video[0]
            got = 0
            for frame in container.decode(stream):
                if (frame.width, frame.height) != (width_px, height_px):
                    raise RuntimeError(
                        f"{path}: decoded size {frame.width}x{frame.height}, "
                        f"expected {width_px}x{height_px}"
                    )
                got += 1
        if got != n_frames:
            raise RuntimeError(f"{path}: {got} frames decode back, {n_frames} were written")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_sample(
    out_dir: str | Path,
    row: Mapping[str, Any],
    *,
    seed: int,
    width_px: int = 640,
    height_px: int = 360,
    codec: str = "libx264",
    crf: int = 16,
    ve_roughness_rms: float = VE_ROUGHNESS_RMS,
    pressure_model: str = "ramp",
) -> None:
    """Write one demo sample: movie, pressure log, per-frame and per-sample truth.

    Parameters
    ----------
    out_dir : path
        Demo folder (created if needed).
    row : mapping
        A row of :func:`demo_sample_table` (sample, gel, batch, rate_ul_min, movie,
        pressure, fps, um_per_px); ``movie`` and ``pressure`` are relative to ``out_dir``.
    seed : int
        Dataset seed; the sample's draws depend on ``(seed, sample)`` only.
    width_px, height_px : int
        Frame size, px.
    codec : {"libx264", "libx265"}
    crf : int
        Constant rate factor. 16 keeps the sensor noise; >= 19 erases much of it.
    ve_roughness_rms : float
        Boundary roughness of the VE bubbles, RMS fraction of the radius.
    pressure_model : {"ramp", "balance"}
        How the pressure log is drawn (module docstring).
    """
    out_dir = Path(out_dir)
    truth = sample_truth(
        str(row["sample"]),
        str(row["gel"]),
        int(row["batch"]),
        float(row["rate_ul_min"]),
        seed=seed,
        width_px=width_px,
        height_px=height_px,
        ve_roughness_rms=ve_roughness_rms,
        pressure_model=pressure_model,
    )
    for key, value in (("fps", truth.fps), ("um_per_px", truth.um_per_px)):
        given = row.get(key)
        if given is not None and not pd.isna(given) and not math.isclose(float(given), value):
            raise ValueError(
                f"sample {truth.sample}: row {key}={given} but the demo at "
                f"{width_px} px wide draws {key}={value}"
            )
    write_movie(
        out_dir / str(row["movie"]),
        iter_sample_frames(truth),
        width_px=width_px,
        height_px=height_px,
        n_frames=truth.n_frames,
        codec=codec,
        crf=crf,
    )
    write_text(out_dir / str(row["pressure"]), sample_log(truth, seed=seed))
    write_csv(out_dir / "truth" / "frames" / f"{truth.sample}.csv", frame_truth_table(truth))
    record = sample_record(truth)
    record.update({"width_px": width_px, "height_px": height_px, "codec": codec, "crf": crf})
    record["ve_roughness_rms"] = float(ve_roughness_rms)
    write_json(out_dir / "truth" / "samples" / f"{truth.sample}.json", record)


def sample_log(truth: SampleTruth, *, seed: int) -> str:
    """The Arduino log of a sample (text): its clocks and Pc, drawn from ``(seed, sample)``;
    the balance model's pressure in the growth window when ``truth.pressure_model`` is
    ``balance``."""
    from cavrheo.synth.pressure import simulate_arduino_log

    balance = truth.pressure_model == "balance"
    return simulate_arduino_log(
        t_start_s=truth.t_start_s,
        t_onset_s=truth.t_onset_s,
        t_collapse_s=truth.t_collapse_s,
        pc_kpa=truth.pc_kpa,
        sample_rate_hz=truth.sample_rate_hz,
        rng=_rng(seed, truth.sample, 2),
        growth_pressure_kpa=(lambda t: balance_pressure_kpa(truth, t)) if balance else None,
    )


def write_sample_sheet(out_dir: str | Path, table: pd.DataFrame) -> None:
    """Write ``samples.tsv`` (tab-separated, one header row) atomically."""
    missing = [
        c
        for c in ("sample", "gel", "batch", "rate_ul_min", "movie", "pressure")
        if c not in table.columns
    ]
    if missing:
        raise ValueError(f"sample table lacks columns {missing}")
    text = table.to_csv(sep="\t", index=False, lineterminator="\n")
    write_text(Path(out_dir) / "samples.tsv", text)


def write_materials(out_dir: str | Path, *, seed: int) -> None:
    """Write materials.tsv, the compression and relaxation CSVs and truth/materials.json.

    Per gel: 4 compression curves (Table 1's C10 per specimen) and 1 relaxation curve
    (Table 2's Prony terms, ``E0 = 6 C10_mean``, held strain 0.10, 4 h), drawn by
    :mod:`cavrheo.synth.materials` with generators seeded from ``(seed, file name)``.
    """
    from cavrheo.synth.materials import compression_curve, relaxation_curve

    out_dir = Path(out_dir)
    rows = []
    truth: dict[str, Any] = {}
    for gel, c10s in TABLE1_C10_KPA.items():
        for i, c10 in enumerate(c10s, start=1):
            rel = f"materials/{gel}_{i}_compression.csv"
            curve = compression_curve(c10, rng=_rng(seed, rel, 3))
            write_csv(out_dir / rel, curve)
            rows.append({"gel": gel, "specimen": str(i), "test": "compression", "path": rel})
        g1, g2, tau1_min, tau2_min = TABLE2_PRONY[gel]
        c10_mean = float(np.mean(c10s))
        e0 = 6.0 * c10_mean
        rel = f"materials/{gel}_1_relaxation.csv"
        curve = relaxation_curve(
            e0,
            g1,
            g2,
            min_to_s(tau1_min),
            min_to_s(tau2_min),
            strain=RELAXATION_STRAIN,
            rng=_rng(seed, rel, 3),
        )
        write_csv(out_dir / rel, curve)
        rows.append({"gel": gel, "specimen": "1", "test": "relaxation", "path": rel})
        truth[gel] = {
            "c10_kpa": {str(i): c for i, c in enumerate(c10s, start=1)},
            "c10_mean_kpa": c10_mean,
            "e0_kpa": e0,
            "g1": g1,
            "g2": g2,
            "tau1_s": min_to_s(tau1_min),
            "tau2_s": min_to_s(tau2_min),
            "e_inf_kpa": e0 * (1.0 - g1 - g2),
            "held_strain": RELAXATION_STRAIN,
            "youngs_modulus_kpa": YOUNGS_MODULUS_KPA[gel],
        }
    write_text(
        out_dir / "materials.tsv",
        pd.DataFrame(rows).to_csv(sep="\t", index=False, lineterminator="\n"),
    )
    write_json(out_dir / "truth" / "materials.json", {"seed": int(seed), "gels": truth})
