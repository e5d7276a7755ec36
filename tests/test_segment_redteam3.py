"""Failures found on the independent scenes of benchmarks/bench_vision_redteam3.py (issue 9).

A folded (wrinkled, non-convex) outline carries structure past the configured
``n_harmonics``: cut there, the series' perimeter is short and R_eff = 2A/P too large.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cavrheo import segment

N_RAYS = 128  # max_rays: the series can carry up to 32 harmonics


def _folded(sd_rad, depth, r0=85.0, seed=1):
    """r(theta) of a circle of radius r0 with 7 narrow inward folds (sd ``sd_rad``, depth
    ``depth`` x 0.6-1.4 of r0)."""
    at = np.random.default_rng(seed).uniform(0, 2 * np.pi, 7)
    w = np.random.default_rng(seed + 9).uniform(0.6, 1.4, 7)

    def fn(theta):
        dep = np.zeros_like(theta)
        for c, k in zip(at, w, strict=True):
            dep += k * np.exp(-0.5 * (np.angle(np.exp(1j * (theta - c))) / sd_rad) ** 2)
        return r0 * (1 - depth * dep)

    return fn


def _r_eff_truth(fn) -> float:
    th = np.linspace(0, 2 * np.pi, 8192, endpoint=False)
    r = fn(th)
    x, y = r * np.cos(th), r * np.sin(th)
    a = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    p = np.sum(np.hypot(np.roll(x, -1) - x, np.roll(y, -1) - y))
    return 2 * a / p


def _series_r_eff(fn, noise_px, seed, n_harmonics=24):
    rng = np.random.default_rng(seed)
    th = (np.arange(N_RAYS) + 0.5) * 2 * np.pi / N_RAYS
    r = fn(th) + rng.normal(0, noise_px, N_RAYS)
    cx, cy = 130.0, 100.0
    ex, ey = cx + r * np.cos(th), cy + r * np.sin(th)
    fit = segment.fit_ellipse_direct(np.column_stack([ex, ey]))
    usable = np.ones(N_RAYS, dtype=bool)
    area, perim, *_ = segment.outline_area_perimeter(
        fit, th, ex, ey, usable, n_harmonics, noise_px=noise_px
    )
    return 2 * area / perim


@pytest.mark.parametrize(("sd_rad", "depth"), [(0.06, 0.03), (0.08, 0.05)])
def test_folded_outline_keeps_its_perimeter(sd_rad, depth):
    # main: +0.47 % and +0.39 % (24 harmonics: the fold bottoms are dropped as outliers,
    # the walls' perimeter lost); now +0.17 % and +0.21 %
    fn = _folded(sd_rad, depth)
    truth = _r_eff_truth(fn)
    errs = [abs(_series_r_eff(fn, 0.05, s) / truth - 1) * 100 for s in range(3)]
    assert max(errs) < 0.25, errs


def test_smooth_noisy_outline_keeps_the_configured_harmonics():
    # noise alone never asks for more harmonics (chance ~3e-4 per harmonic)
    def ellipse(th):
        a, b = 60.0, 50.0
        return a * b / np.sqrt((b * np.cos(th)) ** 2 + (a * np.sin(th)) ** 2)

    th = (np.arange(N_RAYS) + 0.5) * 2 * np.pi / N_RAYS
    grid = (np.arange(N_RAYS) + 0.5) * 2 * np.pi / N_RAYS
    for seed in range(20):
        rng = np.random.default_rng(seed)
        noise = 0.3
        r = ellipse(th) + rng.normal(0, noise, N_RAYS)
        ex, ey = r * np.cos(th), r * np.sin(th)
        fit = segment.fit_ellipse_direct(np.column_stack([ex, ey]))
        phi = np.arctan2(ey - fit.cy_px, ex - fit.cx_px) % (2 * math.pi)
        rad = np.hypot(ex - fit.cx_px, ey - fit.cy_px)
        o = np.argsort(phi)
        n = segment._resolved_harmonics(
            phi[o], rad[o], fit, grid, 24, noise, np.ones(N_RAYS, dtype=bool)
        )
        assert n == 24, (seed, n)
