"""Rolling-shutter readout (cavrheo.rolling_shutter): estimated from the movie, removed from
the frames table, and nothing changed on a global-shutter movie."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pandas as pd
import pytest

from cavrheo import rolling_shutter, validate
from cavrheo.segment import segment_sample
from cavrheo.synth.scene import EllipseState, SceneStyle, ellipse_area_perimeter, render_frame

H, W, N_BG, N_GROW, N_POST = 240, 320, 10, 30, 6
TIP = (150.0, 110.0)


def _state(t: float) -> EllipseState:
    """The bubble t frames after the onset: a fast onset (tau 6 frames), AR 1.3 -> 1.1,
    the centre moving ahead of the needle tip as it grows (0.3 R along x, 0.25 R down)."""
    t = max(t, 0.0)
    s = 75.0 - 60.0 * math.exp(-t / 6.0)
    ar = 1.1 + 0.2 * math.exp(-t / 8.0)
    return EllipseState(TIP[0] + 0.3 * s, TIP[1] + 0.25 * s, s * math.sqrt(ar), s / math.sqrt(ar),
                        30.0)  # fmt: skip


def _movie(folder, readout: float, seed: int = 4):
    """PNG frames (lossless) with rows read over ``readout`` frame intervals (20 bands of
    12 rows, each rendered at its band's time; the frame time is the middle row's); the
    true R_eff (px) and AR of the growth frames at the frame time."""
    folder.mkdir()
    style, rng = SceneStyle(needle_width_px=10.0), np.random.default_rng(seed)
    for i in range(N_BG + N_GROW + N_POST):
        t = i - N_BG
        if 0 <= t < N_GROW:
            img = np.empty((H, W), np.float32)
            for y0 in range(0, H, 12):
                tj = t + readout * ((y0 + 6) / H - 0.5)
                band = render_frame(H, W, _state(tj), style=style, needle_tip_xy_px=TIP,
                                    quantize=False)  # fmt: skip
                img[y0 : y0 + 12] = band[y0 : y0 + 12]
        else:
            img = render_frame(H, W, None, style=style, needle_tip_xy_px=TIP, quantize=False)
        img += rng.normal(0, 1.5, img.shape).astype(np.float32)
        cv2.imwrite(str(folder / f"f{i:04d}.png"), np.clip(np.rint(img), 0, 255).astype(np.uint8))
    truth = []
    for t in range(N_GROW):
        e = _state(t)
        area, perim = ellipse_area_perimeter(e.a_px, e.b_px)
        truth.append((2 * area / perim, e.a_px / e.b_px))
    return np.array(truth)


def _segment(tmp_path, name, folder, options=None, overrides=None):
    out = tmp_path / name
    meta = segment_sample(str(folder), fps=240.0, um_per_px=10.0, options=options,
                          overrides=overrides or {}, frames_csv=out / "frames.csv",
                          outlines_npz=out / "outlines.npz", qc_dir=out / "qc")  # fmt: skip
    frames = pd.read_csv(out / "frames.csv").set_index("frame")
    g = frames.loc[N_BG : N_BG + N_GROW - 1]
    return meta, g, (out / "frames.csv").read_bytes()


@pytest.fixture(scope="module")
def movies(tmp_path_factory):
    base = tmp_path_factory.mktemp("shutter")
    return base, {r: (base / f"T{r:g}", _movie(base / f"T{r:g}", r)) for r in (0.0, 0.8)}


def test_readout_is_estimated_and_the_outline_moved_to_the_frame_time(movies, tmp_path):
    _, mv = movies
    folder, truth = mv[0.8]
    meta, g, _ = _segment(tmp_path, "auto", folder)
    rec = meta["rolling_shutter"]
    assert rec["applied"], rec
    assert abs(rec["readout_frames_estimate"] - 0.8) < 0.15, rec
    assert rec["readout_ms_applied"] == pytest.approx(rec["readout_ms_estimate"])
    json.dumps(rec)  # the side JSON can hold it
    _, raw, _ = _segment(tmp_path, "off", folder, {"rolling_shutter_readout_ms": 0})
    r_px = g["r_eff_mm"].to_numpy() * 100.0
    r_raw = raw["r_eff_mm"].to_numpy() * 100.0
    err, err_raw = np.abs(r_px / truth[:, 0] - 1), np.abs(r_raw / truth[:, 0] - 1)
    ok = np.isfinite(err) & np.isfinite(err_raw)
    assert ok.sum() >= 25
    # frames 1-12 (the onset frame keeps its imaged shape): the readout biases R_eff by
    # ~0.2 % (the shear of the moving centre, the late middle row); corrected, < 0.1 %
    e, e_raw = err[1:13], err_raw[1:13]
    assert np.median(e_raw) > 0.0015
    assert np.median(e) < 0.4 * np.median(e_raw)
    assert np.max(e) < 0.002
    ar, ar_raw = g["ar"].to_numpy(), raw["ar"].to_numpy()
    m = np.isfinite(ar) & np.isfinite(ar_raw)
    assert np.median(np.abs(ar[m] - truth[m, 1])) < 0.5 * np.median(np.abs(ar_raw[m] - truth[m, 1]))
    # a known readout from the config is applied as given
    meta_k, g_k, _ = _segment(tmp_path, "known", folder, {"rolling_shutter_readout_ms": 0.8 / 0.24})
    assert meta_k["rolling_shutter"]["applied"]
    assert meta_k["rolling_shutter"]["readout_ms_applied"] == pytest.approx(0.8 / 0.24)
    err_k = np.abs(g_k["r_eff_mm"].to_numpy() * 100.0 / truth[:, 0] - 1)
    assert np.max(err_k[1:13]) < 0.002


def test_global_shutter_movie_is_not_corrected(movies, tmp_path):
    _, mv = movies
    folder, _ = mv[0.0]
    meta, _, data = _segment(tmp_path, "auto", folder)
    rec = meta["rolling_shutter"]
    assert not rec["applied"], rec
    assert rec["significance"] < 4.0
    assert abs(rec["readout_frames_estimate"]) < 0.1
    # the sample sheet's readout_ms = 0 (a global shutter) over the config's auto
    meta_off, _, data_off = _segment(tmp_path, "off", folder, None, {"readout_ms": 0.0})
    assert data == data_off  # byte-identical frames table
    assert meta_off["overrides"]["readout_ms"] == 0.0
    assert not meta_off["rolling_shutter"]["applied"]


def test_readout_setting_is_validated():
    assert rolling_shutter.parse_readout_ms("auto") is None
    assert rolling_shutter.parse_readout_ms(3.5) == 3.5
    for bad in (-1, "fast", math.nan):
        with pytest.raises(ValueError, match="rolling_shutter_readout_ms"):
            rolling_shutter.parse_readout_ms(bad)
    assert validate.segment_overrides({"readout_ms": " 3.5"})["readout_ms"] == 3.5
    assert validate.segment_overrides({"readout_ms": "auto"})["readout_ms"] == "auto"
    assert "readout_ms" not in validate.segment_overrides({"readout_ms": ""})
    (problem,) = validate._override_problems({"readout_ms": "-2"}, "samples.tsv: row 2")
    assert "row 2, column readout_ms" in problem
    axis = rolling_shutter.readout_axis(640, 360, 180)
    assert axis.name == "rows bottom to top"
    assert axis.tau(np.array([[0.0, 359.0]]))[0] == pytest.approx(-0.5 * 359 / 360)


def _imaged_outlines(readout: float, drift_px: float = 0.0, n: int = 180) -> dict:
    """Exact rolling-shutter images of _state's ellipse (no rendering): each outline point
    at the time its row is read (fixed point), the centre drifting drift_px per frame down."""
    axis = rolling_shutter.readout_axis(W, H, 0)
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)

    def at(times):
        pts = []
        for tk, thk in zip(times, th, strict=True):
            e = _state(tk)
            a = math.radians(e.angle_deg)
            u, v = e.a_px * math.cos(thk), e.b_px * math.sin(thk)
            pts.append((e.cx_px + u * math.cos(a) - v * math.sin(a),
                        e.cy_px + drift_px * tk + u * math.sin(a) + v * math.cos(a)))  # fmt: skip
        return np.array(pts)

    out = {}
    for t in range(1, N_GROW):
        q = at(np.full(n, float(t)))
        for _ in range(8):
            q = at(t + readout * axis.tau(q))
        out[t] = q
    return out


@pytest.mark.parametrize(("readout", "drift_px"), [(0.0, 0.0), (0.8, 0.0), (0.8, 0.6), (0.0, 0.6)])
def test_readout_estimate_recovers_the_truth_on_exact_outlines(readout, drift_px):
    axis = rolling_shutter.readout_axis(W, H, 0)
    outlines = _imaged_outlines(readout, drift_px)
    est = rolling_shutter.estimate_readout(outlines, sorted(outlines), axis)
    applied = est.detected and est.plausible
    assert applied == (readout > 0), est
    assert abs(est.readout_frames - readout) < 0.05, est
    assert ("drift" in est.reason) == (drift_px > 0), est
    if readout:
        fits = rolling_shutter.corrected_shapes(outlines, sorted(outlines), axis, readout)
        for t in (3, 6, 12):  # the corrected ellipse is the bubble at the frame time
            e, fit = _state(t), fits[t][1]
            assert fit.cy_px == pytest.approx(e.cy_px + drift_px * t, abs=0.03)
            assert fit.a_px / fit.b_px == pytest.approx(e.a_px / e.b_px, abs=5e-4)


def test_a_broken_outlines_file_leaves_the_frames_as_segmented(tmp_path):
    frames = tmp_path / "frames.csv"
    frames.write_text("frame,r_eff_mm\n0,\n1,0.2\n")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    rec = rolling_shutter.correct_sample(
        frames, tmp_path / "bad.npz", fps=240.0, um_per_px=10.0, width_px=64, height_px=48,
        rotation_deg=0, onset_frame=1, collapse_frame=None,
        setting=rolling_shutter.ShutterSetting(readout_ms=3.0),
    )  # fmt: skip
    assert not rec["applied"] and "not estimated" in rec["reason"]
    assert frames.read_text() == "frame,r_eff_mm\n0,\n1,0.2\n"


def test_readout_estimate_keeps_capture_time_across_dropped_frames():
    """Frames dropped by the phone: the decoded index skips capture slots, so the rates are
    taken against the slots (``time_s`` x fps), not the index."""
    axis = rolling_shutter.readout_axis(W, H, 0)
    imaged = _imaged_outlines(0.8, 0.6)
    slots = [t for t in sorted(imaged) if t not in (5, 6, 11, 12, 13)]
    decoded = {k: imaged[t] for k, t in enumerate(slots)}  # decoded index -> outline
    table = pd.DataFrame({"frame": list(decoded), "time_s": [t / 240.0 for t in slots]})
    times = rolling_shutter.capture_times(table, 240.0)
    assert times == {k: float(t) for k, t in enumerate(slots)}
    est = rolling_shutter.estimate_readout(decoded, sorted(decoded), axis, times=times)
    assert est.detected and est.plausible and abs(est.readout_frames - 0.8) < 0.05, est
    by_index = rolling_shutter.estimate_readout(decoded, sorted(decoded), axis)
    assert abs(by_index.readout_frames - 0.8) > 0.1, by_index  # the index alone is wrong
    fits = rolling_shutter.corrected_shapes(decoded, sorted(decoded), axis, 0.8, times)
    for k, t in enumerate(slots):
        if t in (3, 8, 15):  # the corrected ellipse is the bubble at its capture time
            e, fit = _state(t), fits[k][1]
            assert fit.cy_px == pytest.approx(e.cy_px + 0.6 * t, abs=0.03)
            assert fit.a_px / fit.b_px == pytest.approx(e.a_px / e.b_px, abs=5e-4)
