"""Speed against accuracy of four segmentation methods on the same frames. By hand::

    python benchmarks/bench_vision_methods.py [--samples 3] [--stride 2]

Methods (each a per-frame function ``frame, background -> (r_eff_px, ar)``; NaN = no result):

- ``fiji_otsu``: what the paper did in Fiji: a global Otsu threshold of the raw frame,
  the particle holding the needle tip with its holes filled, A = pixel count,
  P = traced pixel-outline length, ellipse of the same second moments.
- ``bgsub_contour``: ratio to the pre-roll background (removes vignetting and the
  needle's darkness), fixed threshold 0.8, holes filled, largest particle, pixel contour
  (A = contour area, P = contour length), ``cv2.fitEllipse`` on the contour.
- ``subpixel_dls``: ratio image in a ROI around the blob, bright centre filled, sub-pixel
  contour at the half level (``skimage.measure.find_contours``), needle and border points
  dropped, direct least-squares ellipse; A and P of the raw sub-pixel polygon.
- ``rays_robust``: production ``segment.measure_frame`` from the blob detector (the
  robust path, what every frame would cost without tracking).
- ``rays_tracked``: production ``segment.segment_movie`` over the whole clip (cheap
  path from the previous frame's ellipse, robust path only when unsure); its ms/frame is
  the movie-stage time per growth frame.

Frames: the growth window of demo samples rendered without codec at 640x360 and
1920x1080, and decoded from the 1080p H.264 clip at 64 Mb/s. Writes
results/benchmarks/segmentation_speed_accuracy.csv (one row per method x scene set) and
segmentation_speed_accuracy.png.
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np
import pandas as pd
from bench_vision_scenes import OUT, PHONE_BITRATE, clip, truth_of
from scipy import ndimage
from skimage import measure as skmeasure

from cavrheo import segment, synth, video


def _moment_ellipse(mask: np.ndarray) -> tuple[float, float]:
    """Semi-axes (a, b) of the ellipse with the mask's area and second moments (Fiji)."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    common = math.sqrt(((mu20 - mu02) / 2) ** 2 + mu11**2)
    l1, l2 = (mu20 + mu02) / 2 + common, (mu20 + mu02) / 2 - common
    return 2 * math.sqrt(l1), 2 * math.sqrt(max(l2, 1e-12))


def _component_at(mask: np.ndarray, xy: tuple[float, float] | None) -> np.ndarray | None:
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return None
    if xy is not None:
        row = min(max(int(round(xy[1])), 0), mask.shape[0] - 1)
        col = min(max(int(round(xy[0])), 0), mask.shape[1] - 1)
        lab = labels[row, col]
        if lab > 0:
            return labels == lab
    sizes = np.bincount(labels.ravel())[1:]
    return labels == 1 + int(np.argmax(sizes))


def _contour_measures(mask: np.ndarray) -> tuple[float, float, np.ndarray]:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(contours, key=len)
    return cv2.contourArea(c), cv2.arcLength(c, True), c


def fiji_otsu(frame, background, tip_xy):
    _, dark = cv2.threshold(frame, 0, 1, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    filled = ndimage.binary_fill_holes(dark)
    part = _component_at(filled, tip_xy)
    if part is None:
        return math.nan, math.nan
    area = float(part.sum())
    _, perim, _ = _contour_measures(part)
    a, b = _moment_ellipse(part)
    return 2 * area / perim, a / b


def bgsub_contour(frame, background, tip_xy):
    ratio = frame.astype(np.float32) / np.maximum(background.image, 1.0)
    ratio /= np.median(ratio[::8, ::8])
    filled = ndimage.binary_fill_holes(ratio < 0.8)
    part = _component_at(filled, None)
    if part is None:
        return math.nan, math.nan
    area, perim, contour = _contour_measures(part)
    if len(contour) < 6:
        return math.nan, math.nan
    (_, _), (d1, d2), _ = cv2.fitEllipse(contour)
    return 2 * area / perim, max(d1, d2) / min(d1, d2)


def subpixel_dls(frame, background, tip_xy):
    blob = segment.detect_blob(frame, background)
    if blob is None:
        return math.nan, math.nan
    h, w = frame.shape
    r = 1.6 * blob.radius_px + 6
    x0, x1 = max(0, int(blob.cx_px - r)), min(w, int(blob.cx_px + r) + 1)
    y0, y1 = max(0, int(blob.cy_px - r)), min(h, int(blob.cy_px + r) + 1)
    ratio = frame[y0:y1, x0:x1].astype(np.float32) / np.maximum(background.image[y0:y1, x0:x1], 1)
    ratio /= np.median(ratio[[0, -1], :])
    rim = float(np.percentile(ratio, 2))
    level = 0.5 * (rim + 1.0)
    inside = ndimage.binary_fill_holes(ratio < level)
    img = np.where(inside, np.minimum(ratio, rim), ratio)  # the bright centre filled
    contours = skmeasure.find_contours(img, level)
    if not contours:
        return math.nan, math.nan
    rc = max(contours, key=len)
    xy = np.column_stack([rc[:, 1] + x0, rc[:, 0] + y0])
    xi, yi = np.rint(xy[:, 0]).astype(int), np.rint(xy[:, 1]).astype(int)
    keep = ~background.needle_mask[yi, xi]
    keep &= (xy[:, 0] > 1) & (xy[:, 0] < w - 2) & (xy[:, 1] > 1) & (xy[:, 1] < h - 2)
    fit = segment.fit_ellipse_direct(xy[keep])
    if fit is None:
        return math.nan, math.nan
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    perim = float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())
    return 2 * area / perim, fit.a_px / fit.b_px


def rays_robust(frame, background, tip_xy):
    blob = segment.detect_blob(frame, background)
    if blob is None:
        return math.nan, math.nan
    m = segment.measure_frame(
        frame, background, centre_xy_px=(blob.cx_px, blob.cy_px), radius_px=blob.radius_px
    )
    if not m.ok:
        return math.nan, math.nan
    return m.r_eff_px, m.ellipse.a_px / m.ellipse.b_px


METHODS = {
    "fiji_otsu": fiji_otsu,
    "bgsub_contour": bgsub_contour,
    "subpixel_dls": subpixel_dls,
    "rays_robust": rays_robust,
}


def frames_of(scene: str, sample: str) -> tuple[list[np.ndarray], synth.SampleTruth]:
    if scene.startswith("rendered"):
        w, h = (640, 360) if "640" in scene else (1920, 1080)
        truth = truth_of(sample, w, h)
        return list(synth.iter_sample_frames(truth)), truth
    path, truth = clip(
        sample, width_px=1920, height_px=1080, codec="libx264", bitrate=PHONE_BITRATE["libx264"]
    )
    return list(video.iter_frames(path)), truth


def run(samples: list[str], stride: int) -> pd.DataFrame:
    rows = []
    for scene in ("rendered_640", "rendered_1080", "h264_1080_64M"):
        for sample in samples:
            frames, truth = frames_of(scene, sample)
            table = synth.frame_truth_table(truth)
            px = 1e3 / truth.um_per_px
            model = segment.build_background(np.mean(frames[:10], axis=0), n_frames=10)
            tip = (truth.cx_px, truth.cy_px)
            growth = range(truth.onset_frame, truth.onset_frame + truth.n_growth + 1, stride)
            for name, fn in METHODS.items():
                for f in growth:
                    t0 = time.perf_counter()
                    r_eff, ar = fn(frames[f], model, tip)
                    dt = time.perf_counter() - t0
                    rows.append(_row(scene, sample, name, f, dt, r_eff / px, ar, table))
            t0 = time.perf_counter()
            res = segment.segment_movie(frames, fps=truth.fps, um_per_px=truth.um_per_px)
            per_frame = (time.perf_counter() - t0) / len(frames)
            for f in growth:
                got = res.frames.iloc[f]
                rows.append(
                    _row(scene, sample, "rays_tracked", f, per_frame, got.r_eff_mm, got.ar, table)
                )
            print(scene, sample, flush=True)
    return pd.DataFrame(rows)


def _row(scene, sample, method, frame, dt, r_eff_mm, ar, table) -> dict:
    ref = table.iloc[frame]
    return {
        "scene": scene,
        "sample": sample,
        "method": method,
        "frame": frame,
        "ms": 1e3 * dt,
        "r_eff_rel": r_eff_mm / ref.r_eff_mm - 1.0,
        "ar_abs": abs(ar - ref.ar),
    }


def summary(per_frame: pd.DataFrame) -> pd.DataFrame:
    def agg(g: pd.DataFrame) -> pd.Series:
        ok = g.dropna(subset=["r_eff_rel"])
        return pd.Series(
            {
                "ms_per_frame": g.ms.median(),
                "measured_fraction": len(ok) / len(g),
                "r_eff_median_pct": 100 * ok.r_eff_rel.abs().median(),
                "r_eff_p95_pct": 100 * ok.r_eff_rel.abs().quantile(0.95),
                "r_eff_bias_pct": 100 * ok.r_eff_rel.median(),
                "ar_median": ok.ar_abs.median(),
                "ar_p95": ok.ar_abs.quantile(0.95),
            }
        )

    return (
        per_frame.groupby(["scene", "method"], sort=False)[per_frame.columns]
        .apply(agg)
        .reset_index()
    )


def plot(table: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    markers = dict(zip(table.scene.unique(), "osD", strict=False))
    colours = dict(zip(table.method.unique(), plt.cm.tab10.colors, strict=False))
    for _, r in table.iterrows():
        for ax, col in ((axes[0], "r_eff_median_pct"), (axes[1], "ar_median")):
            ax.scatter(r.ms_per_frame, r[col], marker=markers[r.scene], color=colours[r.method])
    for ax, label, target in (
        (axes[0], "median |R_eff error| (%)", 0.3),
        (axes[1], "median |AR error|", 0.01),
    ):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(target, color="grey", ls="--", lw=1)
        ax.set_xlabel("ms per frame (median)")
        ax.set_ylabel(label)
    handles = [plt.Line2D([], [], color=c, marker="o", ls="", label=m) for m, c in colours.items()]
    handles += [
        plt.Line2D([], [], color="k", marker=mk, ls="", label=s) for s, mk in markers.items()
    ]
    axes[1].legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle("Segmentation methods: time per frame against accuracy (dashed: targets)")
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=3, help="demo samples per scene set")
    parser.add_argument("--stride", type=int, default=2, help="use every n-th growth frame")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    samples = ["E_8000_b1", "VE_1000_b2", "E_2000_b3", "VE_4000_b1"][: args.samples]
    per_frame = run(samples, args.stride)
    per_frame.to_csv(OUT / "segmentation_speed_accuracy_frames.csv", index=False)
    table = summary(per_frame)
    table.to_csv(OUT / "segmentation_speed_accuracy.csv", index=False)
    plot(table, OUT / "segmentation_speed_accuracy.png")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
