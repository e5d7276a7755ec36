"""cavrheo.synth.scene: the rendered outline sits on the true ellipse; the look is as specified."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import least_squares
from skimage.measure import find_contours

from cavrheo.synth.scene import EllipseState, SceneStyle, ellipse_area_perimeter, render_frame

H, W = 360, 640


def _lens_ratio(state: EllipseState, style: SceneStyle, **kw) -> np.ndarray:
    """Noise-free frame divided by the same frame without bubble: the lens transmission."""
    with_bubble = render_frame(H, W, state, style=style, quantize=False, **kw)
    background = render_frame(H, W, None, style=style, quantize=False, time_s=kw.get("time_s", 0.0))
    return with_bubble / background


def _outline_xy(ratio: np.ndarray, style: SceneStyle) -> np.ndarray:
    """The outer contour at the level halfway between rim and background, as (x, y)."""
    level = (1.0 + style.rim_level) / 2.0
    contours = find_contours(ratio, level)
    outer = max(contours, key=len)
    return outer[:, ::-1]


def _signed_distance_px(points_xy: np.ndarray, state: EllipseState) -> np.ndarray:
    """Exact signed distance of points to an ellipse (positive outside), px."""
    t = math.radians(state.angle_deg)
    dx = points_xy[:, 0] - state.cx_px
    dy = points_xy[:, 1] - state.cy_px
    u = dx * math.cos(t) + dy * math.sin(t)
    v = -dx * math.sin(t) + dy * math.cos(t)
    a, b = state.a_px, state.b_px
    out = np.empty(len(u))
    for i, (ui, vi) in enumerate(zip(u, v, strict=True)):
        # Nearest point on the ellipse by minimising over the parameter angle.
        phi0 = math.atan2(vi * a, ui * b)
        phis = phi0 + np.linspace(-0.3, 0.3, 601)
        dist = np.hypot(a * np.cos(phis) - ui, b * np.sin(phis) - vi)
        sign = 1.0 if (ui / a) ** 2 + (vi / b) ** 2 > 1 else -1.0
        out[i] = sign * dist.min()
    return out


def _fit_ellipse(points_xy: np.ndarray) -> EllipseState:
    """Least-squares ellipse through points (first-order geometric distance)."""
    cx0, cy0 = points_xy.mean(axis=0)
    cov = np.cov((points_xy - [cx0, cy0]).T)
    evals, evecs = np.linalg.eigh(cov)
    a0, b0 = math.sqrt(2 * evals[1]), math.sqrt(2 * evals[0])
    t0 = math.atan2(evecs[1, 1], evecs[0, 1])

    def resid(p):
        cx, cy, a, b, t = p
        dx, dy = points_xy[:, 0] - cx, points_xy[:, 1] - cy
        u = dx * math.cos(t) + dy * math.sin(t)
        v = -dx * math.sin(t) + dy * math.cos(t)
        rho = np.hypot(u / a, v / b)
        grad = np.hypot(u / a**2, v / b**2) / rho
        return (rho - 1.0) / grad

    p = least_squares(resid, [cx0, cy0, a0, b0, t0], xtol=1e-12, ftol=1e-12).x
    cx, cy, a, b, t = p
    if b > a:
        a, b, t = b, a, t + math.pi / 2
    angle = (math.degrees(t) + 90.0) % 180.0 - 90.0
    return EllipseState(cx, cy, a, b, angle)


def _angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 90.0) % 180.0 - 90.0)


def test_area_perimeter_exact():
    """Circle: pi r^2 and 2 pi r; ellipse: perimeter against the arc-length integral."""
    area, perim = ellipse_area_perimeter(3.0, 3.0)
    assert area == pytest.approx(9 * math.pi, rel=1e-14)
    assert perim == pytest.approx(6 * math.pi, rel=1e-14)
    a, b = 5.0, 2.0
    arc, _ = quad(lambda t: math.hypot(a * math.sin(t), b * math.cos(t)), 0, 2 * math.pi)
    area, perim = ellipse_area_perimeter(b, a)
    assert area == pytest.approx(math.pi * a * b, rel=1e-14)
    assert perim == pytest.approx(arc, rel=1e-10)


@pytest.mark.parametrize(
    ("a_px", "b_px", "angle_deg"),
    [(12.5, 10.2, 0.0), (40.3, 31.0, 27.0), (80.0, 78.4, -63.5), (25.0, 19.0, 89.0)],
)
def test_half_level_contour_is_the_true_ellipse(a_px, b_px, angle_deg):
    """The 50 % rim-to-background contour of a noise-free frame recovers the ellipse.

    The construction is exact at d = 0, so what is left is find_contours' linear
    interpolation between pixel centres across a 0.7 px erf edge: up to +/- 0.045 px per
    point (measured 0.042 at worst), hence 0.06 px per point; it averages out of the fit,
    which must meet the brief's 0.05 px and 0.2 deg.
    """
    style = SceneStyle()
    truth = EllipseState(W / 2 + 0.37, H / 2 - 0.81, a_px, b_px, angle_deg)
    xy = _outline_xy(_lens_ratio(truth, style, time_s=0.3), style)
    dist = _signed_distance_px(xy[::3], truth)
    assert np.max(np.abs(dist)) < 0.06
    assert abs(dist.mean()) < 0.015
    fit = _fit_ellipse(xy)
    assert fit.cx_px == pytest.approx(truth.cx_px, abs=0.05)
    assert fit.cy_px == pytest.approx(truth.cy_px, abs=0.05)
    assert fit.a_px == pytest.approx(truth.a_px, abs=0.05)
    assert fit.b_px == pytest.approx(truth.b_px, abs=0.05)
    if a_px / b_px > 1.1:  # the angle of a near-circle is not defined to 0.2 deg
        assert _angle_diff_deg(fit.angle_deg, truth.angle_deg) < 0.2


def test_symmetric_motion_blur_keeps_the_mid_state_and_widens_the_edge():
    """Scaled copies placed symmetrically about the frame state (linear growth) blur the
    edge (10-90 % width grows) but leave its 50 % level on the mid state to < 0.05 px.
    A non-scaled state (angle off by 1e-3 deg) takes the full path and must agree."""
    style = SceneStyle()
    mid = EllipseState(320.2, 180.6, 40.0, 32.0, 15.0)
    scales = [1 + k * 0.02 for k in (-3, -2, -1, 1, 2, 3)]  # +/- 2.4 px on the major axis
    blur = [EllipseState(mid.cx_px, mid.cy_px, 40.0 * s, 32.0 * s, 15.0) for s in scales]
    sharp = _lens_ratio(mid, style)
    blurred = _lens_ratio(mid, style, blur_states=blur)
    xy = _outline_xy(blurred, style)
    # Per point 0.06 px as for the sharp edge (interpolation), the mean must stay < 0.02.
    dist = _signed_distance_px(xy[::3], mid)
    assert np.max(np.abs(dist)) < 0.06
    assert abs(dist.mean()) < 0.02

    def edge_width(ratio):
        # The row crosses the outline at x = cx + 39.3 px; start past the inner transition.
        row = ratio[int(round(mid.cy_px)), int(mid.cx_px) + 33 :]
        lo, hi = style.rim_level + 0.1 * (1 - style.rim_level), 1 - 0.1 * (1 - style.rim_level)
        return np.sum((row > lo) & (row < hi))

    assert edge_width(blurred) >= edge_width(sharp) + 2  # 2 px sharp, ~4 px blurred
    full = [EllipseState(s.cx_px, s.cy_px, s.a_px, s.b_px, s.angle_deg + 1e-3) for s in blur]
    blurred_full = _lens_ratio(mid, style, blur_states=full)
    # The two paths differ only in the smooth inner transition (the fast path keeps the
    # mid state's; 0.03 measured); near the outline they must agree to float32 rounding.
    yy, xx = np.mgrid[0:H, 0:W]
    t = math.radians(mid.angle_deg)
    u = (xx - mid.cx_px) * math.cos(t) + (yy - mid.cy_px) * math.sin(t)
    v = -(xx - mid.cx_px) * math.sin(t) + (yy - mid.cy_px) * math.cos(t)
    near_edge = np.abs(np.hypot(u / mid.a_px, v / mid.b_px) - 1.0) < 0.15
    diff = np.abs(blurred_full - blurred)
    assert np.max(diff[near_edge]) < 1e-4
    assert np.max(diff) < 0.05


def test_lens_look_rim_centre_background():
    """Rim 25-40 % of the background just inside the outline, centre 80-110 %, and the
    rim-to-centre transition at 1 - rim_fraction of the radius (+/- 1 px)."""
    style = SceneStyle()
    state = EllipseState(320.0, 180.0, 60.0, 60.0, 0.0)
    ratio = _lens_ratio(state, style)
    row = ratio[180, 320:]
    assert 0.25 <= row[52] <= 0.40  # rim, 8 px inside the outline
    assert 0.80 <= row[0] <= 1.10  # centre
    assert row[70] == pytest.approx(1.0, abs=1e-4)  # background, 10 px outside
    half = (row[0] + style.rim_level) / 2
    crossing = np.argmax(row < half)
    assert crossing == pytest.approx(60 * (1 - style.rim_fraction), abs=1.0)


def test_background_vignetting_drift_and_noise():
    """Corners 25 % darker than the centre; drift 1 + A sin(2 pi t / P); noise sigma
    2-4 grey levels at the background (measured on 3000 pixels: sd error ~1.3 %)."""
    style = SceneStyle()
    clean = render_frame(H, W, None, style=style, quantize=False)
    assert clean[0, 0] / clean[H // 2, W // 2] == pytest.approx(0.75, abs=0.005)
    t = style.drift_period_s / 4
    drifted = render_frame(H, W, None, style=style, time_s=t, quantize=False)
    assert np.allclose(drifted / clean, 1 + style.drift_amplitude, rtol=1e-6)
    noisy = render_frame(H, W, None, style=style, rng=np.random.default_rng(3))
    patch = noisy[150:210, 295:345].astype(float) - clean[150:210, 295:345]
    assert 2.0 <= patch.std() <= 4.0
    assert abs(patch.mean()) < 0.3  # unbiased: 3 sigma / sqrt(3000) ~ 0.17


def test_needle_bar_without_bubble():
    """A dark bar of the given width from the top edge to the tip, nothing below it."""
    style = SceneStyle(needle_width_px=20.0)
    tip = (300.5, 150.0)
    ratio = render_frame(H, W, None, style=style, needle_tip_xy_px=tip, quantize=False)
    ratio = ratio / render_frame(H, W, None, style=style, quantize=False)
    assert ratio[0, 300] == pytest.approx(style.needle_level, abs=1e-3)
    assert ratio[140, 300] == pytest.approx(style.needle_level, abs=1e-3)
    assert ratio[160, 300] == pytest.approx(1.0, abs=1e-3)
    assert ratio[100, 315] == pytest.approx(1.0, abs=1e-3)
    dark = ratio[100] < (1 + style.needle_level) / 2
    assert dark.sum() == 20  # the bar spans x = 290.5 ... 310.5: pixel centres 291 ... 310


def test_bad_input_raises():
    with pytest.raises(ValueError, match="a_px >= b_px"):
        EllipseState(0.0, 0.0, 3.0, 4.0, 0.0)
    with pytest.raises(ValueError, match="needle_from"):
        SceneStyle(needle_from="middle")
    with pytest.raises(ValueError, match="frame size"):
        render_frame(1, 10, None)
