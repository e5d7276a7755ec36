"""Outline families of cavrheo.synth.scene: rough, lobed and penny-shaped outlines.

The truth (area, perimeter, R_eff = 2A/P) is checked against closed forms and quadrature,
and the rendered half-level outline against the truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from skimage.measure import find_contours

from cavrheo import synth
from cavrheo.synth import scene
from cavrheo.synth.scene import EllipseState, SceneStyle

H, W = 360, 640


def _polygon_r_eff(state: EllipseState, style: SceneStyle | None = None) -> float:
    """2A/P of the half-level contour of a noise-free frame (find_contours polygon)."""
    style = style or SceneStyle()
    ratio = scene.render_frame(H, W, state, style=style, quantize=False)
    ratio /= scene.render_frame(H, W, None, style=style, quantize=False)
    xy = max(find_contours(ratio, (1 + style.rim_level) / 2), key=len)[:, ::-1]
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    perim = np.sum(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])))
    return 2 * area / perim


def test_area_perimeter_closed_forms():
    """One mode on a circle: A = pi R^2 (1 + A_k^2 / 2); P against quad. The lens
    |v| = b (1 - (u/a)^2): A = 8ab/3, P = 2 x the parabola's arc length."""
    r, amp, k = 10.0, 0.05, 7
    shape = scene.OutlineShape((k,), (amp,), (0.4,))
    area, perim = scene.outline_area_perimeter(r, r, shape)
    assert area == pytest.approx(math.pi * r**2 * (1 + amp**2 / 2), rel=1e-12)

    def speed(p):
        g = 1 + amp * math.cos(k * p + 0.4)
        dg = -amp * k * math.sin(k * p + 0.4)
        return r * math.hypot(g, dg)

    assert perim == pytest.approx(quad(speed, 0, 2 * math.pi, limit=200)[0], rel=1e-10)
    assert shape.rms == pytest.approx(amp / math.sqrt(2))
    a, b = 50.0, 4.0
    area, perim = scene.outline_area_perimeter(a, b, scene.penny_outline(1.0))
    assert area == pytest.approx(8 * a * b / 3, rel=1e-7)
    arc = quad(lambda x: math.hypot(1.0, 2 * b * x / a**2), -a, a)[0]
    assert perim == pytest.approx(2 * arc, rel=1e-7)
    # The plain shape is the ellipse, exactly.
    assert scene.outline_area_perimeter(5.0, 3.0, scene.OutlineShape()) == (
        scene.ellipse_area_perimeter(5.0, 3.0)
    )


def test_rough_outline_spectrum_and_determinism():
    shape = scene.rough_outline(0.01, np.random.default_rng(4))
    assert shape.modes == tuple(range(3, 21)) and shape.rms == pytest.approx(0.01)
    again = scene.rough_outline(0.01, np.random.default_rng(4))
    assert again == shape
    assert scene.rough_outline(0.0, np.random.default_rng(4)).is_ellipse
    with pytest.raises(ValueError, match="amplitudes"):
        scene.OutlineShape((3,), (0.95,), (0.0,))


@pytest.mark.parametrize(
    ("name", "a_px", "b_px"),
    [
        ("rough2", 60.0, 48.0),
        ("lobed", 80.0, 62.0),
        ("penny", 150.0, 15.0),
        ("rough_penny", 150, 15),
    ],
)
def test_drawn_outline_is_the_shape(name, a_px, b_px):
    """The renderer's signed distance vanishes on the parametric outline (< 2e-3 px: the
    polar table's interpolation), so the half level of the frame is the truth outline."""
    rng = np.random.default_rng(11)
    shape = {
        "rough2": scene.rough_outline(0.02, rng),
        "lobed": scene.lobed_outline(4, 0.15, phase_rad=0.3),
        "penny": scene.penny_outline(1.0),
        "rough_penny": scene.penny_outline(1.0, base=scene.rough_outline(0.01, rng)),
    }[name]
    state = EllipseState(320.3, 180.7, a_px, b_px, 23.0, shape=shape)
    u, v, _, _ = shape.curve(a_px, b_px, np.linspace(0, 2 * math.pi, 3000, endpoint=False))
    t = math.radians(state.angle_deg)
    x = state.cx_px + u * math.cos(t) - v * math.sin(t)
    y = state.cy_px + u * math.sin(t) + v * math.cos(t)
    style = SceneStyle()
    _, d_over_sigma, _ = scene._shaped_geometry(
        x.astype(np.float32), y.astype(np.float32), state, style
    )
    assert np.max(np.abs(d_over_sigma * style.psf_sigma_px)) < 2e-3
    # And outline_polar_radius agrees with the curve's own radius (radially: near sharp
    # tips R changes by ~750 px/rad, so the radial error is larger than the normal one).
    r = scene.outline_polar_radius(state, np.arctan2(y - state.cy_px, x - state.cx_px))
    np.testing.assert_allclose(r, np.hypot(u, v), atol=1e-2)


@pytest.mark.parametrize("kind", ["rough", "lobed"])
def test_rendered_r_eff_matches_truth(kind):
    """The half-level contour's 2A/P (pixel polygon) matches the exact truth as closely as
    it does for the plain ellipse (the polygon's own bias, ~0.04 %, cancels)."""
    rng = np.random.default_rng(5)
    shape = scene.rough_outline(0.015, rng) if kind == "rough" else scene.lobed_outline(3, 0.2)
    a, b = 70.0, 55.0
    plain = EllipseState(321.4, 178.2, a, b, -35.0)
    shaped = EllipseState(321.4, 178.2, a, b, -35.0, shape=shape)
    area, perim = scene.outline_area_perimeter(a, b, shape)
    area_e, perim_e = scene.ellipse_area_perimeter(a, b)
    bias = _polygon_r_eff(plain) / (2 * area_e / perim_e) - 1
    err = _polygon_r_eff(shaped) / (2 * area / perim) - 1
    assert abs(bias) < 1e-3
    assert abs(err - bias) < 2e-4
    # The shape matters at this level: the plain ellipse's R_eff is off by more.
    assert abs((2 * area_e / perim_e) / (2 * area / perim) - 1) > 1e-3


def test_shaped_motion_blur_fast_path_matches_full_path():
    shape = scene.rough_outline(0.01, np.random.default_rng(2))
    mid = EllipseState(320.2, 180.6, 40.0, 32.0, 15.0, shape=shape)
    style = SceneStyle()
    scales = [1 + k * 0.02 for k in (-2, -1, 1, 2)]
    fast = [EllipseState(mid.cx_px, mid.cy_px, 40 * s, 32 * s, 15.0, shape=shape) for s in scales]
    full = [EllipseState(s.cx_px, s.cy_px, s.a_px, s.b_px, 15.0 + 1e-3, shape=shape) for s in fast]
    img_fast = scene.render_frame(H, W, mid, style=style, blur_states=fast, quantize=False)
    img_full = scene.render_frame(H, W, mid, style=style, blur_states=full, quantize=False)
    assert np.max(np.abs(img_fast - img_full)) < 0.05 * style.background_level


@pytest.mark.parametrize("sample", ["VE_2000_b1", "VE_8000_b3"])
def test_demo_ve_bubbles_are_rough_and_their_truth_is_drawn(sample):
    """VE demo bubbles carry 0.6 % RMS roughness; the truth R_eff (2A/P of the rough
    outline) comes back from the rendered frame as well as an ellipse's does."""
    gel, rate, batch = sample.split("_")
    truth = synth.sample_truth(sample, gel, int(batch[1:]), int(rate), seed=3)
    assert truth.variant.roughness_rms == synth.VE_ROUGHNESS_RMS
    table = synth.frame_truth_table(truth)
    f = truth.onset_frame + truth.n_growth // 2
    t = (f - truth.onset_frame) / truth.fps
    state = synth.ellipse_at(truth, t)
    assert state.shape is not None and state.shape.rms == pytest.approx(0.006)
    r_px = table.r_eff_mm[f] * 1e3 / truth.um_per_px
    measured = _polygon_r_eff(state, synth.dataset.scene_style(truth))
    assert measured / r_px - 1 == pytest.approx(0.0, abs=1e-3)
    smooth = synth.sample_truth(sample, gel, int(batch[1:]), int(rate), seed=3, ve_roughness_rms=0)
    assert synth.ellipse_at(smooth, t).shape is None
    np.testing.assert_allclose(synth.frame_truth_table(smooth).r_eff_mm, table.r_eff_mm)
