"""Rolling shutter (issue 9): the readout estimated from the movie, and the outline corrected.

Run by hand::

    python benchmarks/bench_vision_shutter.py              # the grid + the breaking cases
    python benchmarks/bench_vision_shutter.py --quick      # 640x360 only, one seed
    python benchmarks/bench_vision_shutter.py --same       # global-shutter identity, 9 movies
    python benchmarks/bench_vision_shutter.py --redteam 2  # the redteam rolling_shutter family
    python benchmarks/bench_vision_shutter.py --redteam 1 --redteam-families all   # every family

Scenes: ``bench_vision_redteam.py``'s renderer (imported: phone colour video, thick rim,
particles, gradient, noise, gamma, libx264), but each row band of ``--band-rows`` rows
(default 2 px at 640x360) is rendered at its own readout time
``t + T (y_band / H - 1/2)`` (``T`` the readout time, frame intervals; truth at the frame
time = the middle row's), where the redteam family uses 12 bands. Grid (each scene at every T,
the same seed: T = 0 is its global-shutter twin): T in 0, 0.25,
0.5, 0.9; a fast onset (tau 8 frames) and a slower one (tau 14); 640x360 and 1280x720.
Breaking cases: little growth (r0 60 -> r1 80 px), a bubble near the top edge
(centre at 0.2 H), a drifting bubble (0.6 px/frame down, 0.3 across, on top of its growth).

Each movie is segmented twice by the workflow's movie stage (``segment_sample`` and
``sample_kinetics`` through ``bench_vision_redteam.run_stage``): ``before`` with
``rolling_shutter_readout_ms: 0`` (no correction: main's behaviour) and ``after`` with the
config's (``auto``: estimated, corrected when distinguishable from zero). Measured against
truth: readout estimate and its sd, applied or not, R_eff error (median, p95, signed median
over the first 10 growth frames), AR error, AR-minimum time error.

``--same``: the 9 global-shutter movies of ``bench_vision_same.py`` (demo 1080p H.264/HEVC,
demo 640x360, four independent families, the laser strip) segmented with ``auto`` and with
0: estimate, applied, frames tables byte-identical (results/benchmarks/vision_shutter_same.csv).

Writes results/benchmarks/vision_shutter.csv (one row per movie and variant) and
vision_shutter.png (estimate vs truth; AR-minimum time error and R_eff error before/after).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import bench_vision_redteam as rt
import cv2
import numpy as np
import pandas as pd


def render_rows(ol: rt.Outline, kind: str, y0: int, y1: int, w: int) -> np.ndarray:
    """Pixel-averaged bubble transmission of rows y0..y1-1 (1 outside the bubble)."""
    t = np.ones((y1 - y0, w))
    rm = ol.r_max() + 3
    x0, x1 = max(int(ol.cx - rm), 0), min(int(ol.cx + rm) + 2, w)
    ya, yb = max(int(ol.cy - rm), y0), min(int(ol.cy + rm) + 2, y1)
    if x1 <= x0 or yb <= ya:
        return t
    yy, xx = np.mgrid[ya:yb, x0:x1].astype(float)
    val, d1, _ = rt.bubble_field(ol, kind, xx.ravel(), yy.ravel())
    band = np.abs(d1) < 1.5
    if band.any():
        off = (np.arange(rt.SUB) + 0.5) / rt.SUB - 0.5
        ox, oy = np.meshgrid(off, off)
        bx = (xx.ravel()[band][:, None] + ox.ravel()[None, :]).ravel()
        by = (yy.ravel()[band][:, None] + oy.ravel()[None, :]).ravel()
        sv, _, _ = rt.bubble_field(ol, kind, bx, by)
        val[band] = sv.reshape(-1, rt.SUB * rt.SUB).mean(axis=1)
    t[ya - y0 : yb - y0, x0:x1] = val.reshape(yy.shape)
    return t


class Drifting(rt.Outline):
    """An outline whose centre also drifts at a constant velocity (px/frame)."""

    drift = (0.0, 0.0)

    def __init__(self, sc, t, rough, tip, ndir):
        super().__init__(sc, t, rough, tip, ndir)
        self.cx += self.drift[0] * max(t, 0.0)
        self.cy += self.drift[1] * max(t, 0.0)


def make_shutter_movie(sc: rt.Scene, folder: Path, readout: float, band_rows: int,
                       tip_y: float | None = None, drift=(0.0, 0.0)):  # fmt: skip
    """``bench_vision_redteam.make_movie`` with a fine rolling shutter (module doc)."""
    rng = np.random.default_rng(sc.seed)
    h, w = sc.height, sc.width
    tip, ndir = rt.needle_geometry(sc)
    if tip_y is not None:
        tip = np.array([tip[0], tip_y * h])
    needle = rt.needle_field(h, w, tip, ndir, sc.needle_half_px * sc.scale)
    illum = rt.illumination(sc, rng)
    particles = rt.Particles(sc, rng)
    rough = rt.roughness(np.random.default_rng(sc.seed + 3), sc.rough_rms)
    kernel = rt.pillbox(sc.psf_px)
    path = folder / f"{sc.name}.mp4"
    proc = rt.ffmpeg_writer(path, sc, True)
    cls = type("D", (Drifting,), {"drift": tuple(drift)})
    rows, last = [], None
    edges = list(range(0, h, band_rows)) + [h]
    for i in range(rt.N_PRE + rt.N_GROW + rt.N_POST):
        t = i - rt.N_PRE
        row = dict(frame=i, phase="pre" if t < 0 else "growth" if t < rt.N_GROW else "post")
        if 0 <= t < rt.N_GROW:
            ol = cls(sc, t, rough, tip, ndir)
            area, perim, r_eff = ol.truth()
            row.update(area_px2=area, perimeter_px=perim, r_eff_px=r_eff, ar=ol.ar,
                       cx_px=ol.cx, cy_px=ol.cy)  # fmt: skip
            last = ol
            T = np.ones((h, w))
            for y0, y1 in zip(edges[:-1], edges[1:], strict=True):
                tj = t + readout * ((y0 + y1) / (2 * h) - 0.5)
                T[y0:y1] = render_rows(cls(sc, tj, rough, tip, ndir), sc.lens, y0, y1, w)
        elif t >= rt.N_GROW:
            T = rt.remnant_field(sc, rng, np.array([last.cx, last.cy]), last.r_max(), t - rt.N_GROW)
        else:
            T = np.ones((h, w))
        particles.step()
        lin = illum * T * needle * particles.field()
        lin = cv2.filter2D(lin, -1, kernel, borderType=cv2.BORDER_REFLECT)
        img = np.stack([rt.expose(lin * c, sc, rng, 1.0) for c in rt.TINT], axis=-1)
        proc.stdin.write(np.ascontiguousarray(img).tobytes())
        rows.append(row)
    proc.stdin.close()
    if proc.wait() != 0:
        raise RuntimeError(f"ffmpeg failed for {path}")
    return path, pd.DataFrame(rows)


def cases(quick: bool) -> list[dict]:
    """(label, scene, readout, tip_y, drift) of every movie."""
    out = []
    seeds = [0] if quick else [0, 1]
    sizes = [(640, 360)] if quick else [(640, 360), (1280, 720)]
    for (w, h), seed, tau, readout in (
        (s, sd, tau, r) for s in sizes for sd in seeds for tau in (8.0, 14.0)
        for r in (0.0, 0.25, 0.5, 0.9)
    ):  # fmt: skip
        if w > 640 and (seed > 0 or tau > 8):
            continue
        rng = np.random.default_rng(900 + seed)
        k = w / 640
        sc = rt.Scene(family="shutter", seed=900 + seed + int(tau) * 1000,
                   width=w, height=h, um_per_px=20.0 / k, codec="phone", crf=22,
                   tau_frames=tau, r0_px=22.0 * k, r1_px=115.0 * k, psf_px=1.5 * k,
                   ar_kind="logparab", angle_deg=float(rng.uniform(0, 180)),
                   ar_min=float(rng.uniform(1.06, 1.14)), ar_start=float(rng.uniform(1.28, 1.4)),
                   t_min_frames=float(rng.uniform(13, 22)))  # fmt: skip
        out.append(dict(case="grid", scene=sc, readout=readout, tip_y=None, drift=(0.0, 0.0)))
    base = out[0]["scene"]
    for readout in (0.0, 0.9):
        sd = 5000  # the same scene at both readouts
        out += [
            dict(case="little_growth", readout=readout, tip_y=None, drift=(0.0, 0.0),
                 scene=replace(base, seed=sd + 1, r0_px=60.0, r1_px=80.0, tau_frames=8.0)),
            dict(case="near_top", readout=readout, tip_y=0.2, drift=(0.0, 0.0),
                 scene=replace(base, seed=sd + 2, needle_side="top", needle_angle_deg=0.0,
                               r1_px=60.0)),
            dict(case="drifting", readout=readout, tip_y=None, drift=(0.3, 0.6),
                 scene=replace(base, seed=sd + 3)),
        ]  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="640x360, one seed")
    ap.add_argument("--band-rows", type=int, default=2, help="rows per readout band (640x360)")
    ap.add_argument("--keep", default="", help="folder to keep the movies in")
    ap.add_argument("--reuse", action="store_true", help="reuse movies kept in --keep")
    ap.add_argument("--tag", default="")
    ap.add_argument("--same", action="store_true", help="only the global-shutter identity")
    ap.add_argument("--redteam", type=int, default=0, help="only N redteam movies per family")
    ap.add_argument("--redteam-families", default="rolling_shutter", help="comma list or all")
    ap.add_argument("--rescore", action="store_true", help="twin errors, chart, summary again "
                    "from vision_shutter{tag}.csv and the kept files")  # fmt: skip
    args = ap.parse_args()
    rt.OUT.mkdir(parents=True, exist_ok=True)
    cfg = rt.load_config()
    before = {**cfg, "segment": {**cfg["segment"], "rolling_shutter_readout_ms": 0}}
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="shutter_"))
    tmp.mkdir(parents=True, exist_ok=True)
    if args.same:
        identity(tmp)
        return
    if args.redteam:
        redteam(tmp, args.redteam, args.redteam_families)
        return
    if args.rescore:
        df = twin_errors(pd.read_csv(rt.OUT / f"vision_shutter{args.tag}.csv"), tmp)
        df.to_csv(rt.OUT / f"vision_shutter{args.tag}.csv", index=False)
        chart(df, rt.OUT / f"vision_shutter{args.tag}.png")
        summary(df)
        return
    rows = []
    for c in cases(args.quick):
        sc = c["scene"]
        sc = replace(sc, family=f"{c['case']}_r{c['readout']:g}")
        t0 = time.time()
        band = max(1, int(round(args.band_rows * sc.scale)))
        folder = tmp / "movies"
        folder.mkdir(exist_ok=True)
        if args.reuse and (folder / f"{sc.name}.mp4").exists():
            path = folder / f"{sc.name}.mp4"
            truth = pd.read_csv(folder / f"{sc.name}_truth.csv")
        else:
            path, truth = make_shutter_movie(sc, folder, c["readout"], band, c["tip_y"],
                                             c["drift"])  # fmt: skip
            truth.to_csv(folder / f"{sc.name}_truth.csv", index=False)
        t_render = time.time() - t0
        for variant, conf in (("before", before), ("after", cfg)):
            work = tmp / variant
            work.mkdir(exist_ok=True)
            fr, meta, kin, cpu = rt.run_stage(path, rt.FPS, sc.um_per_px, work, conf)
            row, pf = rt.score_scene(sc, truth, fr, meta, kin, cpu)
            g = pf[pf.r_eff_px.notna()]
            early = g[g.frame < rt.N_PRE + 10]
            signed = (early.r_eff_px / early.r_eff_true_px - 1) * 100
            shut = meta.get("rolling_shutter", {})
            rows.append({
                "case": c["case"], "scene": sc.name, "size": f"{sc.width}x{sc.height}",
                "tau_frames": sc.tau_frames, "readout_true": c["readout"], "variant": variant,
                "readout_est": shut.get("readout_frames_estimate", math.nan),
                "readout_sd": shut.get("readout_sd_frames", math.nan),
                "significance": shut.get("significance", math.nan),
                "applied": bool(shut.get("applied", False)),
                "readout_applied": shut.get("readout_ms_applied", 0.0) * rt.FPS / 1000.0,
                "recall": row["recall"], "r_eff_median_pct": row["r_eff_median_pct"],
                "r_eff_p95_pct": row["r_eff_p95_pct"],
                "r_eff_early_signed_pct": float(signed.median()) if len(signed) else math.nan,
                "ar_median": row["ar_median"], "turn_kind": row["turn_kind"],
                "turn_err_frames": row["turn_err_frames"], "cpu_s": cpu,
                "shutter_reason": shut.get("reason", ""),
            })  # fmt: skip
            r = rows[-1]
            print(f"{sc.name:34s} {variant:6s} render {t_render:5.1f}s T {c['readout']:.2f} "
                  f"est {r['readout_est']:+.3f}+-{r['readout_sd']:.3f} applied {r['applied']!s:5s} "
                  f"R_eff med {r['r_eff_median_pct']:.3f}% p95 {r['r_eff_p95_pct']:.3f}% "
                  f"early {r['r_eff_early_signed_pct']:+.3f}% AR {r['ar_median']:.4f} "
                  f"turn {r['turn_kind']} {r['turn_err_frames']:+.2f}", flush=True)  # fmt: skip
    df = twin_errors(pd.DataFrame(rows), tmp)
    df.to_csv(rt.OUT / f"vision_shutter{args.tag}.csv", index=False)
    chart(df, rt.OUT / f"vision_shutter{args.tag}.png")
    summary(df)


def identity(tmp: Path) -> None:
    """The 9 global-shutter movies of bench_vision_same.py through ``segment_sample`` with
    the config's ``auto`` and with ``rolling_shutter_readout_ms: 0``: estimate, applied,
    and whether the frames tables are byte-identical."""
    from bench_vision_same import movies

    from cavrheo.segment import segment_sample

    seg = rt.load_config()["segment"]
    rows = []
    for name, path, fps, um in movies(0.0):
        out = {}
        for variant, opts in (("auto", seg), ("off", {**seg, "rolling_shutter_readout_ms": 0})):
            work = tmp / "same" / name / variant
            meta = segment_sample(str(path), fps=fps, um_per_px=um, options=opts, overrides={},
                                  frames_csv=work / "frames.csv", outlines_npz=work / "o.npz",
                                  qc_dir=work / "qc")  # fmt: skip
            out[variant] = (meta, (work / "frames.csv").read_bytes())
        rec = out["auto"][0].get("rolling_shutter", {})
        rows.append({"movie": name, "readout_est": rec.get("readout_frames_estimate"),
                     "readout_sd": rec.get("readout_sd_frames"),
                     "significance": rec.get("significance"), "applied": rec.get("applied"),
                     "identical": out["auto"][1] == out["off"][1],
                     "reason": rec.get("reason", "")})  # fmt: skip
        print(rows[-1], flush=True)
    pd.DataFrame(rows).to_csv(rt.OUT / "vision_shutter_same.csv", index=False)


def redteam(tmp: Path, reps: int, families: str) -> None:
    """bench_vision_redteam.py's families at 640x360 (``rolling_shutter``: 12 bands, readout
    0.8 frame; ``all``: every family, the others global-shutter), before (readout 0) and
    after (auto): readout estimate, applied, AR-minimum time, R_eff and AR errors."""
    cfg = rt.load_config()
    before = {**cfg, "segment": {**cfg["segment"], "rolling_shutter_readout_ms": 0}}
    rows = []
    scenes = rt.family_scenes(reps, False)
    if families != "all":
        scenes = [s for s in scenes if s.family in families.split(",")]
    for sc in scenes:
        folder = tmp / "redteam"
        folder.mkdir(parents=True, exist_ok=True)
        kept = (folder / f"{sc.name}{'.mov' if sc.codec == 'hevc_mov' else '.mp4'}").exists()
        path, truth = rt.make_movie(sc, folder, render=not kept)
        for variant, conf in (("before", before), ("after", cfg)):
            work = folder / variant
            work.mkdir(exist_ok=True)
            fr, meta, kin, cpu = rt.run_stage(path, rt.FPS, sc.um_per_px, work, conf)
            row, _ = rt.score_scene(sc, truth, fr, meta, kin, cpu)
            shut = meta.get("rolling_shutter", {})
            rows.append({"scene": sc.name, "family": sc.family, "variant": variant, "readout_true": sc.rolling_shutter,
                         "readout_est": shut.get("readout_frames_estimate"),
                         "readout_sd": shut.get("readout_sd_frames"),
                         "applied": shut.get("applied"), "turn_kind": row["turn_kind"],
                         "turn_kind_true": row["turn_kind_true"],
                         "turn_err_frames": row["turn_err_frames"],
                         "r_eff_median_pct": row["r_eff_median_pct"],
                         "r_eff_p95_pct": row["r_eff_p95_pct"], "ar_median": row["ar_median"],
                         "cpu_s": cpu})  # fmt: skip
            print(rows[-1], flush=True)
    tag = "" if families == "rolling_shutter" else f"_{families.replace(',', '_')}"
    pd.DataFrame(rows).to_csv(rt.OUT / f"vision_shutter_redteam{tag}.csv", index=False)


def twin_errors(df: pd.DataFrame, tmp: Path) -> pd.DataFrame:
    """The readout's own error: each movie against its global-shutter twin (the same
    scene, seed and noise at T = 0, measured with the config), over the first 10 growth
    frames: median |R_eff - R_eff twin| / R_eff true (%) and median |AR - AR twin|; and
    the AR-minimum time less the twin's (frames)."""
    out = df.copy()
    out["twin_r_eff_pct"], out["twin_ar"], out["twin_turn_frames"] = math.nan, math.nan, math.nan
    for k, r in out.iterrows():
        twin = r.scene.replace(f"_r{r.readout_true:g}_", "_r0_")
        tw = out[(out.scene == twin) & (out.variant == "after")]
        if len(tw):
            out.loc[k, "twin_turn_frames"] = r.turn_err_frames - float(tw.turn_err_frames.iloc[0])
        path, tpath = tmp / r.variant / f"{r.scene}.csv", tmp / "after" / f"{twin}.csv"
        if not (path.exists() and tpath.exists()):
            continue
        truth = pd.read_csv(tmp / "movies" / f"{r.scene}_truth.csv").set_index("frame")
        g = truth[truth.phase == "growth"].index[:10]
        a, b = pd.read_csv(path).set_index("frame"), pd.read_csv(tpath).set_index("frame")
        px = int(r["size"].split("x")[0]) / 640 / 0.020  # px per mm (20 um/px at 640)
        dr = ((a.r_eff_mm[g] - b.r_eff_mm[g]) * px / truth.r_eff_px[g]).abs() * 100
        out.loc[k, "twin_r_eff_pct"] = float(dr.median())
        out.loc[k, "twin_ar"] = float((a.ar[g] - b.ar[g]).abs().median())
    return out


def summary(df: pd.DataFrame) -> None:
    a = df[df.variant == "after"]
    b = df[df.variant == "before"].set_index("scene")
    for (case, size, ro), g in a.groupby(["case", "size", "readout_true"]):
        bb = b.loc[g.scene]
        print(f"{case:14s} {size:9s} T {ro:.2f}: est {g.readout_est.mean():+.3f} "
              f"(sd {g.readout_sd.mean():.3f}) applied {int(g.applied.sum())}/{len(g)}; "
              f"|turn err| {bb.turn_err_frames.abs().max():.2f} -> {g.turn_err_frames.abs().max():.2f}; "
              f"R_eff med {bb.r_eff_median_pct.median():.3f} -> {g.r_eff_median_pct.median():.3f} %; "
              f"early signed {bb.r_eff_early_signed_pct.median():+.3f} -> "
              f"{g.r_eff_early_signed_pct.median():+.3f} %; vs twin R_eff "
              f"{bb.twin_r_eff_pct.median():.3f} -> {g.twin_r_eff_pct.median():.3f} %, AR "
              f"{bb.twin_ar.median():.4f} -> {g.twin_ar.median():.4f}, |turn - twin| max "
              f"{bb.twin_turn_frames.abs().max():.2f} -> {g.twin_turn_frames.abs().max():.2f}")  # fmt: skip


def chart(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = df[df.variant == "after"].reset_index(drop=True)
    b = df[df.variant == "before"].set_index("scene").loc[a.scene].reset_index()
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.4))
    ax = axes[0]
    for case, m in (("grid", "o"), ("little_growth", "s"), ("near_top", "^"), ("drifting", "x")):
        g = a[a.case == case]
        ax.errorbar(g.readout_true + 0.01 * (g.tau_frames > 8), g.readout_est, yerr=g.readout_sd,
                    fmt=m, ms=5, capsize=2, label=case, ls="none")  # fmt: skip
    ax.plot([0, 1], [0, 1], "k--", lw=0.8)
    ax.set_ylim(-0.3, 1.4)
    ax.set_xlabel("readout time, truth (frame intervals)")
    ax.set_ylabel("estimated from the movie (+- sd)")
    ax.legend(fontsize=7)
    keep = a.readout_true > 0
    x = np.arange(int(keep.sum()))
    labels = [f"{c[:6]} {s[:4]} tau{t:g} T{r:g}" for c, s, t, r in
              zip(a.case[keep], a["size"][keep], a.tau_frames[keep], a.readout_true[keep],
                  strict=True)]  # fmt: skip
    for ax, col, lab, goal in (
        (axes[1], "turn_err_frames", "AR-minimum time error vs truth (frames)", 1.0),
        (axes[2], "twin_r_eff_pct", "|R_eff - global-shutter twin|, first 10 frames (%)", None),
        (axes[3], "twin_ar", "|AR - global-shutter twin|, first 10 frames", None),
    ):
        ax.plot(x, b[col][keep], "kx", label="before (no correction)")
        ax.plot(x, a[col][keep], "o", color="tab:blue", label="after")
        if goal is not None:
            for gl in (goal, -goal):
                ax.axhline(gl, color="r", ls="--", lw=0.8)
        ax.set_xticks(x, labels, rotation=90, fontsize=6)
        ax.set_ylabel(lab, fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    main()
