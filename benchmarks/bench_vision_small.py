"""Small bubbles: a bubble that nucleates at needle-tip size and grows (issue 9). By hand::

    python benchmarks/bench_vision_small.py                      # 2 reps of every variant
    python benchmarks/bench_vision_small.py --reps 1 --psfs 0.8
    git show main:src/cavrheo/segment.py > /tmp/seg_main.py
    python benchmarks/bench_vision_small.py --baseline /tmp/seg_main.py
    python benchmarks/bench_vision_small.py --single 3           # single frames, no codec

A family the demo does not make: at 640x360 (36 um/px) a thin needle (8 px, a 30G needle's
0.31 mm) ends at the centre of a bubble whose semi-minor axis b grows geometrically from
~5 px to ~40 px over 40 frames (as many frames per octave of b), AR 1.1-1.35, smooth or
1 % RMS rough (modes 3-20), drawn by ``bench_vision_families.render`` (its exact renderer:
pixel coverage of the outline from 16 x 16 sub-samples, since the 4x4 fill is off by up to
~0.05 px, 0.5 % of R_eff at b = 10 px; lens profile scaled with the radius, vignetting, drift, shot + read noise, Gaussian
PSF of sd ``--psfs`` px) and encoded by libx264 at CRF 16, and at CRF 23 with twice the
sensor noise added before encoding (the noise the codec then smears into blocks). After
the collapse crack-like remnant lines stay, fading.

Scored per growth frame against the truth (the drawn polygon's 2A/P) and charted against
b (true semi-minor axis of the base ellipse, px) and against the PSF: recall (an R_eff
given), median and p95 of |R_eff error|, and the share of frames measured wrong (error
> 1.5 %, the p95 goal: such a frame should have been ``unsure``). The break point per
variant is the smallest b from which every b bin meets recall >= 0.98 (frames inside the
growth window), median <= 0.3 % and p95 <= 1.5 %. ``--baseline SEGMENT_PY`` runs another
segment.py on the same clips (same frames, interleaved).

Writes results/benchmarks/vision_small_frames.csv (per frame, both trees), vision_small.csv
(per variant x b bin), vision_small_breaks.csv and vision_small.png.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from bench_vision import load_baseline  # noqa: E402
from bench_vision_families import (  # noqa: E402
    Family,
    _area_perimeter,
    _cracks,
    _outline,
    _static_base,
    render,
)
from bench_vision_scenes import CLIPS, OUT  # noqa: E402

from cavrheo import segment, synth, video  # noqa: E402

H, W = 360, 640
UM_PER_PX = 23040 / W
N_PRE, N_GROWTH, N_POST = 15, 40, 15
NEEDLE_PX = 8.0
B_BINS = [4, 6, 8, 10, 12, 14, 17, 20, 25, 32, 45]


@dataclass(frozen=True)
class Variant:
    rough_rms: float  # RMS roughness of the radius, fraction
    crf: int
    noise_extra: float  # sd of extra sensor noise added before encoding, grey levels
    psf_px: float

    @property
    def name(self) -> str:
        kind = "smooth" if self.rough_rms == 0 else f"rough_{100 * self.rough_rms:g}"
        return f"{kind}_crf{self.crf}_psf{self.psf_px:g}"


def variants(psfs: list[float]) -> list[Variant]:
    return [
        Variant(rough, crf, extra, psf)
        for psf in psfs
        for rough in (0.0, 0.01)
        for crf, extra in ((16, 0.0), (23, 3.0))
    ]


INTRA = False  # --intra: every frame a key frame (no temporal prediction)


def make_small_clip(v: Variant, seed: int):
    """Encode (once) one movie of a variant; returns its path and per-frame truth."""
    path = CLIPS / f"small_{v.name}_s{seed}_exact{'_intra' if INTRA else ''}.mp4"
    cached = path.exists()
    rng = np.random.default_rng([seed, int(100 * v.psf_px), v.crf, int(1000 * v.rough_rms), 5])
    b0, b1 = rng.uniform(4.5, 5.5), rng.uniform(38, 42)
    ar_lo, ar_hi = rng.uniform(1.1, 1.2), rng.uniform(1.25, 1.35)
    angle0 = rng.uniform(-90, 90)
    cx = W / 2 + rng.uniform(-0.1, 0.1) * W
    cy = H / 2 + rng.uniform(-0.1, 0.1) * H
    fam = Family("small", rough_rms=v.rough_rms)
    base = _static_base(H, W, rng, needle_xy=(cx, cy), texture=False, needle_width_px=NEEDLE_PX)
    theta = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    remnant = _cracks(np.random.default_rng(seed + 5), cx, cy, b1 * 1.1, 6)
    rows, frames = [], []
    for i in range(N_PRE + N_GROWTH + N_POST):
        t = i - N_PRE
        drift = 1 + 0.03 * math.sin(2 * math.pi * i / 480)
        poly, truth = None, dict(frame=i, phase="pre", r_eff_px=np.nan, b_px=np.nan)
        if 0 <= t < N_GROWTH:
            b = b0 * (b1 / b0) ** (t / (N_GROWTH - 1))
            ar = ar_lo + (ar_hi - ar_lo) * t / (N_GROWTH - 1)
            scale = b * math.sqrt(ar)  # _outline's scale is sqrt(a b)
            r = _outline(fam, seed * 7 + 1, theta, scale, ar, angle0 + 3 * math.sin(t / 9))
            poly = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
            area, perim = _area_perimeter(poly[:, 0], poly[:, 1])
            truth.update(phase="growth", r_eff_px=2 * area / perim, b_px=b, ar=ar)
        elif t >= N_GROWTH:
            truth["phase"] = "post"
        rows.append(truth)
        if cached:
            continue
        level = 1.0 if t < N_GROWTH else 0.45 + 0.5 * (t - N_GROWTH) / N_POST
        polar = (cx, cy, theta, r) if poly is not None else None
        frame = render(H, W, poly, fam=fam, scale_px=scale if poly is not None else 1.0,
                       base=base * drift, rng=rng, remnant=remnant, remnant_level=level,
                       psf_px=v.psf_px, polar=polar)  # fmt: skip
        if v.noise_extra:
            noisy = frame + v.noise_extra * rng.standard_normal(frame.shape)
            frame = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        frames.append(frame)
    if not cached and INTRA:
        CLIPS.mkdir(parents=True, exist_ok=True)
        _write_intra(path, frames, v.crf)
    elif not cached:
        CLIPS.mkdir(parents=True, exist_ok=True)
        synth.write_movie(path, iter(frames), width_px=W, height_px=H, n_frames=len(frames),
                          crf=v.crf)  # fmt: skip
    return path, pd.DataFrame(rows)


def _write_intra(path, frames, crf: int) -> None:
    """The same libx264 encoding as synth.write_movie, every frame intra-coded."""
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(
        str(path), (W, H), pix_fmt_in="gray", pix_fmt_out="yuv420p", fps=synth.FPS,
        codec="libx264", quality=None, macro_block_size=2, ffmpeg_log_level="error",
        output_params=["-crf", str(int(crf)), "-preset", "veryfast", "-g", "1"],
    )  # fmt: skip
    writer.send(None)
    for f in frames:
        writer.send(np.ascontiguousarray(f))
    writer.close()


def run(module, path) -> tuple[pd.DataFrame, segment.MovieResult]:
    """``module.segment_movie`` on the clip, with each frame's reason and edge width."""
    extra = {}
    tracker = module._MovieTracker
    row_of = tracker._row

    def _row(self, index, m, quality):
        if m is not None:
            extra[index] = (m.reason, m.edge_width_px, m.quality)
        return row_of(self, index, m, quality)

    tracker._row = _row
    try:
        res = module.segment_movie(video.iter_frames(path), fps=240.0, um_per_px=UM_PER_PX)
    finally:
        tracker._row = row_of
    got = res.frames.set_index("frame")
    got["reason"] = [extra.get(i, ("", math.nan, ""))[0] for i in got.index]
    got["edge_width_px"] = [extra.get(i, ("", math.nan, ""))[1] for i in got.index]
    return got, res


def score(v: Variant, seed: int, tree: str, module) -> pd.DataFrame:
    path, truth = make_small_clip(v, seed)
    got, res = run(module, path)
    got = got.reindex(truth.frame)
    out = truth.copy()
    out["r_eff_rel"] = got["r_eff_mm"].to_numpy() / (out.r_eff_px * UM_PER_PX / 1000) - 1
    for col in ("quality", "measures", "reason", "edge_width_px", "detected", "edge_noise_px"):
        out[col] = got[col].to_numpy()
    out["r_eff_sd_pct"] = 100 * (got["r_eff_sd_mm"] / got["r_eff_mm"]).to_numpy()
    out["in_window"] = (out.frame >= (res.onset_frame if res.onset_frame is not None else 1e9)) & (
        out.frame < (res.collapse_frame if res.collapse_frame is not None else 1e9)
    )
    out.insert(0, "tree", tree)
    out.insert(1, "variant", v.name)
    out.insert(2, "seed", seed)
    for k in ("rough_rms", "crf", "psf_px"):
        out[k] = getattr(v, k)
    out["onset_err"] = (res.onset_frame - N_PRE) if res.onset_frame is not None else np.nan
    out["collapse_err"] = (
        (res.collapse_frame - N_PRE - N_GROWTH) if res.collapse_frame is not None else np.nan
    )
    return out


def summarise(frames: pd.DataFrame) -> pd.DataFrame:
    g = frames[frames.phase == "growth"].copy()
    g["b_bin"] = pd.cut(g.b_px, B_BINS, right=False)
    g["b_lo"] = g.b_bin.map(lambda iv: iv.left).astype(float)
    g["err"] = 100 * g.r_eff_rel.abs()
    rows = []
    for (tree, var, b_lo), s in g.groupby(["tree", "variant", "b_lo"], sort=True):
        m = s[np.isfinite(s.err)]
        rows.append(dict(
            tree=tree, variant=var, b_lo=b_lo, psf_px=s.psf_px.iloc[0], crf=s.crf.iloc[0],
            n=len(s), recall=len(m) / len(s), recall_window=len(m) / max(s.in_window.sum(), 1),
            median_pct=m.err.median(), p95_pct=m.err.quantile(0.95),
            bias_pct=100 * m.r_eff_rel.median(), wrong=float((m.err > 1.5).sum() / len(s)),
            edge_width_px=s.edge_width_px.median(),
        ))  # fmt: skip
    return pd.DataFrame(rows)


def breaks(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (tree, var), s in table.groupby(["tree", "variant"]):
        s = s.sort_values("b_lo")
        bad = (s.recall < 0.98) | ~(s.median_pct <= 0.3) | ~(s.p95_pct <= 1.5)
        bad_lo = s.b_lo[bad]
        brk = float(s.b_lo[s.b_lo > bad_lo.max()].min()) if len(bad_lo) else float(s.b_lo.min())
        rows.append(dict(tree=tree, variant=var, break_b_px=brk,
                         wrong_frames=float((s.wrong * s.n).sum()), n=int(s.n.sum())))  # fmt: skip
    return pd.DataFrame(rows)


def chart(table: pd.DataFrame, brk: pd.DataFrame, path) -> None:
    trees = list(dict.fromkeys(table.tree))
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    for j, tree in enumerate(trees):
        t = table[table.tree == tree]
        ls = "-" if j == len(trees) - 1 else ":"
        for var, s in t.groupby("variant"):
            c = f"C{sorted(table.variant.unique()).index(var) % 10}"
            x = s.b_lo + np.diff(B_BINS).min() / 2
            lab = var if j == len(trees) - 1 else None
            axes[0, 0].plot(x, s.recall, ls, color=c, marker=".", label=lab)
            axes[0, 1].plot(x, s.median_pct, ls, color=c, marker=".")
            axes[1, 0].plot(x, s.p95_pct, ls, color=c, marker=".")
    for ax, target, label in [
        (axes[0, 0], 0.98, "recall of growth frames"),
        (axes[0, 1], 0.3, "R_eff median |error| (%)"),
        (axes[1, 0], 1.5, "R_eff p95 |error| (%)"),
    ]:
        ax.axhline(target, color="r", ls="--", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("true semi-minor axis b (px), bin start + 1")
        ax.set_title(label + f"  ({' dotted, '.join(trees)} solid)", fontsize=8)
        if "error" in label:
            ax.set_yscale("log")
    b_last = brk[brk.tree == trees[-1]]
    for _, r in b_last.iterrows():
        axes[0, 0].axvline(r.break_b_px, color="grey", lw=0.5, ls=":")
    axes[0, 0].legend(fontsize=6)
    ax = axes[1, 1]
    b = brk[brk.tree == trees[-1]].copy()
    b["psf"] = b.variant.str.extract(r"psf([\d.]+)").astype(float)
    for kind, s in b.groupby(b.variant.str.replace(r"_psf[\d.]+", "", regex=True)):
        ax.plot(s.psf, s.break_b_px, "o-", label=kind)
    ax.set_xlabel("PSF sd (px); edge width 25-75 % ~ 1.35 sqrt(psf^2 + 1/12)")
    ax.set_ylabel(f"break: smallest b (px) meeting the goals ({trees[-1]})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})


def single_frames(seeds: int) -> pd.DataFrame:
    """Part 0 (``--single``): one frame, no codec, measured from the true centre
    (``measure_frame``, ``min_semi_minor_px`` 0) with the edge profile fit (step 6b) on
    and off: the R_eff error against b and the PSF by itself."""
    rows = []
    fam = Family("small")
    theta = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    for psf in (0.7, 1.0, 1.4):
        for b in (6.0, 8.0, 10.0, 12.0, 14.0, 20.0, 30.0):
            for seed in range(seeds):
                rng = np.random.default_rng([seed, int(10 * b), int(10 * psf)])
                cx, cy = 320.3 + rng.uniform(-1, 1), 180.6 + rng.uniform(-1, 1)
                base = _static_base(H, W, rng, needle_xy=(cx, cy), texture=False,
                                    needle_width_px=NEEDLE_PX)  # fmt: skip
                scale = b * math.sqrt(1.2)
                r = _outline(fam, seed, theta, scale, 1.2, rng.uniform(-90, 90))
                poly = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
                area, perim = _area_perimeter(poly[:, 0], poly[:, 1])
                pre = [render(H, W, None, fam=fam, scale_px=1.0, base=base, rng=rng,
                              psf_px=psf) for _ in range(10)]  # fmt: skip
                model = segment.build_background(np.mean(pre, axis=0), n_frames=10)
                frame = render(H, W, poly, fam=fam, scale_px=scale, base=base, rng=rng,
                               psf_px=psf, polar=(cx, cy, theta, r))  # fmt: skip
                for fit in (False, True):
                    opts = segment.SegmentOptions(min_semi_minor_px=0.0, fit_edge_profile=fit)
                    m = segment.measure_frame(frame, model, centre_xy_px=(cx, cy),
                                              radius_px=scale, options=opts)  # fmt: skip
                    rows.append(dict(psf_px=psf, b_px=b, seed=seed, profile_fit=fit,
                                     ok=m.ok, edge_width_px=m.edge_width_px,
                                     r_eff_rel=m.r_eff_px / (2 * area / perim) - 1))  # fmt: skip
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "vision_small_single.csv", index=False)
    agg = table.groupby(["psf_px", "b_px", "profile_fit"]).agg(
        ok=("ok", "mean"), signed_median_pct=("r_eff_rel", lambda v: 100 * v.median()),
        width_px=("edge_width_px", "median"),
    )  # fmt: skip
    print(agg.unstack("profile_fit").round(3).to_string())
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=2)
    parser.add_argument("--psfs", default="0.7,1.0,1.4", help="PSF sd values, px")
    parser.add_argument("--baseline", default="", help="another segment.py, same clips")
    parser.add_argument("--single", type=int, default=0, metavar="SEEDS",
                        help="only part 0: single frames, profile fit on / off")  # fmt: skip
    parser.add_argument("--intra", action="store_true",
                        help="encode every frame intra (isolates the codec's temporal "
                        "prediction); clips and CSVs get an _intra suffix")  # fmt: skip
    args = parser.parse_args()
    global INTRA
    INTRA = args.intra
    if args.single:
        single_frames(args.single)
        return
    trees = [("this", segment)]
    if args.baseline:
        trees.insert(0, ("baseline", load_baseline(args.baseline)))
    out = []
    for v in variants([float(p) for p in args.psfs.split(",")]):
        for seed in range(args.reps):
            for tree, module in trees:
                f = score(v, seed, tree, module)
                out.append(f)
                g = f[f.phase == "growth"]
                print(f"{tree:8s} {v.name:24s} s{seed}: recall "
                      f"{np.isfinite(g.r_eff_rel).mean():.3f}, median "
                      f"{100 * g.r_eff_rel.abs().median():.3f} %, max "
                      f"{100 * g.r_eff_rel.abs().max():.2f} %, onset/collapse err "
                      f"{g.onset_err.iloc[0]}/{g.collapse_err.iloc[0]}", flush=True)  # fmt: skip
    frames = pd.concat(out, ignore_index=True)
    sfx = "_intra" if INTRA else ""
    OUT.mkdir(parents=True, exist_ok=True)
    frames.to_csv(OUT / f"vision_small_frames{sfx}.csv", index=False)
    table = summarise(frames)
    table.to_csv(OUT / f"vision_small{sfx}.csv", index=False)
    brk = breaks(table)
    brk.to_csv(OUT / f"vision_small_breaks{sfx}.csv", index=False)
    chart(table, brk, OUT / f"vision_small{sfx}.png")
    pooled = frames[frames.phase == "growth"]
    for tree, s in pooled.groupby("tree", sort=False):
        m = s[np.isfinite(s.r_eff_rel)]
        post = frames[(frames.tree == tree) & (frames.phase == "post")]
        print(f"{tree}: recall {len(m) / len(s):.3f}, median "
              f"{100 * m.r_eff_rel.abs().median():.3f} %, p95 "
              f"{100 * m.r_eff_rel.abs().quantile(0.95):.3f} %, wrong (> 1.5 %) "
              f"{int((m.r_eff_rel.abs() > 0.015).sum())} of {len(s)}, post FP "
              f"{(post.detected == 1).mean():.3f}")  # fmt: skip
        for lo, hi in ((4, 8), (8, 12), (12, 17), (17, 25), (25, 45)):
            sb = s[(s.b_px >= lo) & (s.b_px < hi)]
            mb = sb[np.isfinite(sb.r_eff_rel)]
            print(f"  b {lo}-{hi} px: recall {len(mb) / max(len(sb), 1):.3f}, median "
                  f"{100 * mb.r_eff_rel.abs().median():.3f} %, p95 "
                  f"{100 * mb.r_eff_rel.abs().quantile(0.95):.3f} %, bias "
                  f"{100 * mb.r_eff_rel.median():+.3f} %, wrong "
                  f"{int((mb.r_eff_rel.abs() > 0.015).sum())} of {len(sb)}")  # fmt: skip
    print(brk.to_string(index=False))


if __name__ == "__main__":
    main()
