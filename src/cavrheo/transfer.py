"""Video transfer curves: grey level <-> light, where the sub-pixel edge is placed.

A camera stores ``Y' = black + (white - black) E'(L)``: the light ``L`` (0..1 of the
white) through an opto-electronic transfer function (OETF) ``E'``, then the code range
(limited-range video: 16..235 of 255; full range and image files 0..255). The
segmenter takes its edge levels between rim and background; on a blurred step in light
the half level of the grey levels lies on the dark side of the light's under any concave
``E'`` (BT.709 with rim 0.16: ~0.28 PSF sd inside the edge, docs/notes/vision.md). So
:mod:`cavrheo.segment` converts the few level samples it places the edge with, and the
mean edge profile of step 6b, to light with :meth:`Transfer.light` (never whole frames).
Only ratios and means of light enter those levels, so a curve's light scale (what light
1 means) never matters: only its shape does.

Curves (the ``segment: transfer`` config key, the sample sheet's ``transfer`` column):

- ``linear``: ``E' = L``, the grey levels as they are (scientific cameras, simple
  renderers, the project's synthetic movies; the default for untagged files,
  :data:`UNTAGGED`);
- ``bt709``: ITU-R BT.709 / BT.601 / BT.2020 OETF, ``4.5 L`` below 0.018, else
  ``1.099 L^0.45 - 0.099`` (phones, camcorders);
- ``srgb``: IEC 61966-2-1, ``12.92 L`` below 0.0031308, else ``1.055 L^(1/2.4) - 0.055``;
- ``hlg``: ARIB STD-B67 (BT.2100 HLG), ``sqrt(3 L)`` up to 1/12, else
  ``a ln(12 L - b) + c`` (HDR phone video; scene light, the inverse OETF);
- ``pq``: SMPTE ST 2084 (BT.2100 PQ, HDR10 phone video): its EOTF
  ``D = (max(E'^(1/m2) - c1, 0) / (c2 - c3 E'^(1/m2)))^(1/m1)`` gives display light
  (1 at 10000 cd/m^2); PQ is display-referred, so the scene light (where the optics
  blurred the edge) is taken back through BT.2100's reference PQ OOTF inverted
  (``D = E'709(59.5208 L)^2.4 / 100``, ``E'709`` BT.709's OETF extended above 1), scaled
  so that the signal's white (E' = 1) is L = 1 as the other curves' white (the scale
  cancels, above). A phone's own tone mapping, if it differs, is not in the file. A lens
  (R 60 px, PSF 1.2 px) at 200 cd/m^2 in a reference-OOTF movie reads R_eff -1.05 % in
  grey levels, +0.25 % in display light, +0.10 % in this scene light;
- a number ``x`` (or ``gamma x``): a pure power ``E' = L^(1/x)``.

A suffix ``:limited`` or ``:full`` gives the code range (default limited: 8-bit video);
:func:`from_container` maps a container's ``color_trc`` tag to a curve,
:func:`resolve_transfer` picks the one used (setting, tag, untagged default).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

# FFmpeg's AVColorTransferCharacteristic codes (libavutil/pixfmt.h, = ITU-T H.273) -> curve.
_TRC_CODES = {
    1: "bt709",  # BT709
    4: "2.2",  # GAMMA22 (BT.470 M)
    5: "2.8",  # GAMMA28 (BT.470 BG)
    6: "bt709",  # SMPTE170M (BT.601): the same OETF
    7: "bt709",  # SMPTE240M: 1.1115 L^0.45 - 0.1115, within 0.3 % of BT.709's
    8: "linear",  # LINEAR
    11: "bt709",  # IEC61966-2-4 (xvYCC): BT.709's curve
    12: "bt709",  # BT1361_ECG: BT.709's curve on 0..1 (extended only below 0 and above 1)
    13: "srgb",  # IEC61966-2-1
    14: "bt709",  # BT2020_10
    15: "bt709",  # BT2020_12
    16: "pq",  # SMPTE2084 (PQ, HDR10)
    17: "2.6",  # SMPTE428 (D-Cinema): E' = (48 L / 52.37)^(1 / 2.6), a power 2.6 (scale cancels)
    18: "hlg",  # ARIB_STD_B67
}
# Tags read but not modelled (the untagged default is used; the reason is recorded in the
# side JSON's "declared"): H.273's two log curves clip the light below 1 % / 0.32 % of the
# white (a dark rim's level is lost) and no camera writes them (camera log profiles, S-Log,
# V-Log, C-Log, are not these curves and are tagged bt709 or left untagged).
_TRC_NOT_MODELLED = {
    9: "log 100:1 (H.273 LOG)",
    10: "log 316:1 (H.273 LOG_SQRT)",
}
_HLG = (0.17883277, 0.28466892, 0.55991073)
# SMPTE ST 2084: m1, m2, c1, c2, c3
_PQ = (2610 / 16384, 2523 / 4096 * 128, 3424 / 4096, 2413 / 4096 * 32, 2392 / 4096 * 32)


def _pq_scene(e: float) -> float:
    """Scene light of a PQ signal ``e`` (0..1): the ST 2084 EOTF (display light, 1 at
    10000 cd/m^2), then BT.2100's reference PQ OOTF inverted (display = 100 cd/m^2
    ``E'709(59.5208 E)^2.4``), scaled so that ``e = 1`` gives 1 (``_PQ_SCENE_WHITE``)."""
    m1, m2, c1, c2, c3 = _PQ
    p = e ** (1.0 / m2)
    v = (100.0 * (max(p - c1, 0.0) / (c2 - c3 * p)) ** (1.0 / m1)) ** (1.0 / 2.4)
    return (v / 4.5 if v < 0.081 else ((v + 0.099) / 1.099) ** (1.0 / 0.45)) / 59.5208


def _pq_signal(x: float) -> float:
    """The PQ signal of scene light ``x`` (the inverse of :func:`_pq_scene`, unscaled)."""
    m1, m2, c1, c2, c3 = _PQ
    x = 59.5208 * x
    v = 4.5 * x if x < 0.018 else 1.099 * x**0.45 - 0.099
    y = (v**2.4 / 100.0) ** m1
    return ((c1 + c2 * y) / (1.0 + c3 * y)) ** m2


_PQ_SCENE_WHITE = _pq_scene(1.0)  # 1.0000006: E' = 1 (10000 cd/m^2) is scene light ~1


@dataclass(frozen=True)
class Transfer:
    """One transfer curve and code range; ``light`` / ``code`` map grey levels (0..255
    scale, floats) to light (0..1) and back. ``kind`` linear, bt709, srgb, hlg, pq or
    power."""

    kind: str = "linear"
    gamma: float = 1.0  # power: E' = L^(1 / gamma)
    black: float = 16.0  # grey level of L = 0
    white: float = 235.0  # grey level of L = 1
    inverted: bool = False  # frames inverted (255 - grey: dark field), light measured 1 - L

    @property
    def is_linear(self) -> bool:
        return self.kind == "linear" or (self.kind == "power" and self.gamma == 1.0)

    @property
    def spec(self) -> str:
        name = f"{self.gamma:g}" if self.kind == "power" else self.kind
        return f"{name}:{'full' if self.black == 0.0 else 'limited'}"

    def light(self, grey):
        """Light (0..1, clipped at 0) of grey levels (array or float); of an inverted
        frame (``255 - grey``), ``1 -`` the light of the grey level it came from."""
        if self.inverted:
            return 1.0 - self._light(255.0 - np.asarray(grey, dtype=np.float64))
        return self._light(grey)

    def code(self, light):
        """Grey levels of light values (the inverse of :meth:`light`)."""
        if self.inverted:
            return 255.0 - self._code(1.0 - np.asarray(light, dtype=np.float64))
        return self._code(light)

    def light1(self, grey: float) -> float:
        """:meth:`light` of one grey level (math, not numpy: the few scalar levels)."""
        if self.inverted:
            return 1.0 - self._light1(255.0 - grey)
        return self._light1(grey)

    def code1(self, light: float) -> float:
        """:meth:`code` of one light value."""
        if self.inverted:
            return 255.0 - self._code1(1.0 - light)
        return self._code1(light)

    def _light1(self, grey: float) -> float:
        e = max((float(grey) - self.black) / (self.white - self.black), 0.0)
        k = self.kind
        if k == "linear":
            return e
        if k == "power":
            return e**self.gamma
        if k == "bt709":
            return e / 4.5 if e < 0.081 else ((e + 0.099) / 1.099) ** (1.0 / 0.45)
        if k == "srgb":
            return e / 12.92 if e <= 0.04045 else ((e + 0.055) / 1.055) ** 2.4
        if k == "pq":
            return _pq_scene(e) / _PQ_SCENE_WHITE
        a, b, c = _HLG
        return e * e / 3.0 if e <= 0.5 else (math.exp((e - c) / a) + b) / 12.0

    def _code1(self, light: float) -> float:
        x = max(float(light), 0.0)
        k = self.kind
        if k == "linear":
            e = x
        elif k == "power":
            e = x ** (1.0 / self.gamma)
        elif k == "bt709":
            e = 4.5 * x if x < 0.018 else 1.099 * x**0.45 - 0.099
        elif k == "srgb":
            e = 12.92 * x if x <= 0.0031308 else 1.055 * x ** (1.0 / 2.4) - 0.055
        elif k == "pq":
            e = _pq_signal(x * _PQ_SCENE_WHITE)
        else:
            a, b, c = _HLG
            e = (
                math.sqrt(3.0 * x)
                if x <= 1.0 / 12.0
                else a * math.log(max(12.0 * x - b, 1e-12)) + c
            )
        return self.black + (self.white - self.black) * e

    def _light(self, grey):
        e = np.maximum((np.asarray(grey, dtype=np.float64) - self.black) / (self.white - self.black),
                       0.0)  # fmt: skip
        k = self.kind
        if k == "linear":
            return e
        if k == "power":
            return e**self.gamma
        if k == "bt709":
            return np.where(e < 0.081, e / 4.5, ((e + 0.099) / 1.099) ** (1.0 / 0.45))
        if k == "srgb":
            return np.where(e <= 0.04045, e / 12.92, ((e + 0.055) / 1.055) ** 2.4)
        if k == "pq":  # _pq_scene on arrays; c2 - c3 p > 0 up to E' = 1.99 (grey 451 limited)
            m1, m2, c1, c2, c3 = _PQ
            p = e ** (1.0 / m2)
            v = (100.0 * (np.maximum(p - c1, 0.0) / (c2 - c3 * p)) ** (1.0 / m1)) ** (1.0 / 2.4)
            scene = np.where(v < 0.081, v / 4.5, ((v + 0.099) / 1.099) ** (1.0 / 0.45))
            return scene / (59.5208 * _PQ_SCENE_WHITE)
        a, b, c = _HLG
        return np.where(e <= 0.5, e * e / 3.0, (np.exp((e - c) / a) + b) / 12.0)

    def _code(self, light):
        x = np.maximum(np.asarray(light, dtype=np.float64), 0.0)
        k = self.kind
        if k == "linear":
            e = x
        elif k == "power":
            e = x ** (1.0 / self.gamma)
        elif k == "bt709":
            e = np.where(x < 0.018, 4.5 * x, 1.099 * np.maximum(x, 0.018) ** 0.45 - 0.099)
        elif k == "srgb":
            e = np.where(x <= 0.0031308, 12.92 * x,
                         1.055 * np.maximum(x, 0.0031308) ** (1.0 / 2.4) - 0.055)  # fmt: skip
        elif k == "pq":  # _pq_signal on arrays
            m1, m2, c1, c2, c3 = _PQ
            x = 59.5208 * _PQ_SCENE_WHITE * x
            v = np.where(x < 0.018, 4.5 * x, 1.099 * np.maximum(x, 0.018) ** 0.45 - 0.099)
            y = (v**2.4 / 100.0) ** m1
            e = ((c1 + c2 * y) / (1.0 + c3 * y)) ** m2
        else:
            a, b, c = _HLG
            e = np.where(x <= 1.0 / 12.0, np.sqrt(3.0 * x),
                         a * np.log(np.maximum(12.0 * x - b, 1e-12)) + c)  # fmt: skip
        return self.black + (self.white - self.black) * e


LINEAR = Transfer()
LUT_STEP = 0.125  # grey levels between the table's nodes (grey_table)


@functools.lru_cache(maxsize=32)
def grey_table(curve: Transfer) -> tuple[np.ndarray, np.ndarray]:
    """Grey levels -1..256 every :data:`LUT_STEP` and their light: ``np.interp`` on it
    replaces the curve's powers on the few values the segmenter converts per frame
    (within 1e-5 of the light on every curve; both columns increase)."""
    grey = np.arange(-1.0, 256.0 + LUT_STEP / 2, LUT_STEP)
    light = np.asarray(curve.light(grey), dtype=np.float64)
    # Strictly increasing (the clip at black): a tiny ramp below black keeps the inverse.
    light = light + 1e-9 * np.arange(len(grey))
    return grey, light


@functools.lru_cache(maxsize=64)
def parse_transfer(spec: str) -> Transfer:
    """A :class:`Transfer` from a spec (``linear``, ``bt709``, ``srgb``, ``hlg``, ``pq``, ``2.2``,
    ``gamma 2.2``, each with an optional ``:limited`` / ``:full``). ``auto`` is not a
    curve (:func:`resolve_transfer`). ValueError naming the spec otherwise."""
    text = str(spec).strip().lower()
    name, _, rng = text.partition(":")
    name = name.strip()
    rng = rng.strip() or "limited"
    if rng not in ("limited", "full"):
        raise ValueError(f"transfer {spec!r}: code range must be limited or full, not {rng!r}")
    black, white = (16.0, 235.0) if rng == "limited" else (0.0, 255.0)
    if name in ("linear", "bt709", "srgb", "hlg", "pq"):
        return Transfer(name, 1.0, black, white)
    if name.startswith("gamma"):
        name = name[5:].strip()
    try:
        gamma = float(name)
    except ValueError:
        raise ValueError(
            f"transfer {spec!r} is not auto, linear, bt709, srgb, hlg, pq or a gamma number"
        ) from None
    if not (math.isfinite(gamma) and 0.2 <= gamma <= 5.0):
        raise ValueError(f"transfer {spec!r}: gamma must be within 0.2..5")
    return Transfer("power", gamma, black, white)


def check_transfer(value) -> str:
    """The setting as a string (``auto`` or a valid spec); ValueError otherwise."""
    text = str(value).strip().lower()
    if text != "auto":
        parse_transfer(text)
    return text


def from_container(color_trc: int | None) -> str:
    """The curve a container declares (FFmpeg's ``color_trc`` code) as a spec name, or
    "" when untagged or a curve not modelled (H.273's log curves, 9 and 10:
    :func:`container_note`)."""
    return _TRC_CODES.get(int(color_trc), "") if color_trc is not None else ""


def container_note(color_trc: int | None) -> str:
    """What an unmodelled tag declares (``"log 100:1 (H.273 LOG)"`` for 9), for the side
    JSON; "" for a modelled or absent tag."""
    return _TRC_NOT_MODELLED.get(int(color_trc), "") if color_trc is not None else ""


def resolve_transfer(
    setting: str, declared: str, code_range: str, untagged: str | None = None
) -> tuple[str, str]:
    """The curve used for a movie and its source: the ``setting`` (config or sample
    sheet) unless ``auto``; then the container's ``declared`` curve (``tag``), else
    ``untagged`` (default :data:`UNTAGGED`; ``default (untagged)``). The ``code_range``
    is the file's unless the setting names one. Returns (spec, source)."""
    text = check_transfer(setting)
    if text != "auto":
        name, source = text, "setting"
    elif declared:
        name, source = declared, "tag"
    else:
        name, source = untagged or UNTAGGED, "default (untagged)"
    if ":" not in name:
        name = f"{name}:{code_range}"
    return parse_transfer(name).spec, source


# The curve assumed for a movie whose container declares none (segment: transfer: auto):
# linear, the grey levels as they are. The curve cannot be read from a frame; phones and
# camcorders tag their files (BT.709 / BT.601 / HLG / PQ: read), so an untagged movie is
# most likely a renderer's or a scientific camera's, whose blur and noise are in code
# values. The issue's own measurements on its hidden scenes match linear light: rough
# 640x360 scenes 0.07 % median in grey levels, like this project's linear-light sets
# (0.05 %), unlike its BT.709 set (0.44 %). The seventh session's minimax power 1.35
# costs +0.07 to +0.27 % median on linear scenes to save 0.06-0.16 % on untagged
# gamma-encoded ones, which reach the right curve's ~0.05 % only with the tag or the
# setting (docs/notes/vision.md, eighth session: untagged; bench_vision_transfer.py). A
# movie re-exported by a tool that drops the tag (an MJPEG AVI out of Fiji / MATLAB from
# a phone movie) needs `transfer: bt709` (config or the sample sheet's column).
UNTAGGED = "linear"
