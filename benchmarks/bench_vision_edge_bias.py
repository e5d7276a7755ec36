"""Where the residual R_eff bias at large R comes from (issue 9): the imaging chain's
transfer (gamma), the rim's shape and step 6b's profile fit, at 640x360 and 1920x1080.
Run by hand::

    python benchmarks/bench_vision_redteam.py --keep /tmp/rt      # renders the movies once
    python benchmarks/bench_vision_edge_bias.py --keep /tmp/rt    # movies + single frames
    python benchmarks/bench_vision_edge_bias.py --single-only     # no movies needed

Part 1 (``--keep``): the redteam movies (``bench_vision_redteam.py``'s renderer and
encoders), every ``--every``-th growth frame measured by ``segment.measure_frame`` from the
true centre (no tracker), the background the mean of the pre-roll frames, in four
variants: ``as_is``; ``no_profile`` (``fit_edge_profile`` false: the half-level crossings
only); ``linear`` (every frame and the background linearised with the renderer's own
transfer before measuring: ``((Y - 16) / 219)^gamma``, the decoded limited-range luma; an
oracle a movie does not give); ``linear_no_profile``. The per-scene signed median R_eff
error separates the transfer's share (``as_is`` - ``linear``) from the rest.

Part 2: single frames without a codec (the same renderer, a pure power-law transfer,
no luma offset) of a thick-rim lens (plain, phone-sharpened, defocused) and a thin rim,
at gamma 2.2 and 1.0 and at both sizes (1080p: geometry x 3, PSF x 2, as the redteam's
1080p scenes), three growth times.

Writes results/benchmarks/vision_edge_bias.csv (part 1, per scene and variant) and
vision_edge_bias_single.csv (part 2, per frame).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_vision_redteam as rt  # noqa: E402

from cavrheo import segment, video  # noqa: E402

SCENES = ("phone_640_0,phone_640_1,rough_ve_640_400,low_light_640_1100,"
          "defocus_particles_640_600,hevc_thin_640_100,tip_at_edge_640_1200,"
          "dark_flicker_640_300,specular_640_200,phone_1920_0,rough_ve_1920_400,"
          "hevc_thin_1920_100")  # fmt: skip


def _linear(frame: np.ndarray, gamma: float) -> np.ndarray:
    return (255.0 * (np.maximum(frame.astype(np.float32) - 16.0, 0.5) / 219.0) ** gamma).astype(
        np.float32
    )


VARIANTS = {
    "as_is": (False, {}),
    "no_profile": (False, {"fit_edge_profile": False}),
    "linear": (True, {}),
    "linear_no_profile": (True, {"fit_edge_profile": False}),
}


def movie_part(keep: Path, names: list[str], every: int) -> pd.DataFrame:
    scenes = {s.name: s for s in rt.family_scenes(2, True)}
    rows = []
    for name in names:
        sc = scenes[name]
        ext = ".mov" if sc.codec == "hevc_mov" else ".mp4"
        path = keep / f"{name}{ext}"
        if not path.exists():
            print(f"{name}: no movie in {keep} (run bench_vision_redteam.py --keep first)")
            continue
        _, truth = rt.make_movie(sc, keep, render=False)
        frames = list(video.iter_frames(str(path)))
        idx = range(rt.N_PRE + 4, rt.N_PRE + rt.N_GROW, every)
        for var, (lin, kw) in VARIANTS.items():
            gamma = sc.gamma if lin else 0.0

            def tf(f, gamma=gamma):
                return _linear(f, gamma) if gamma else f.astype(np.float32)

            back = segment.build_background(
                np.mean([tf(f) for f in frames[: rt.N_PRE]], axis=0), n_frames=rt.N_PRE
            )
            opts = segment.SegmentOptions(**kw)
            err = []
            for i in idx:
                t = truth.iloc[i]
                m = segment.measure_frame(tf(frames[i]), back, centre_xy_px=(t.cx_px, t.cy_px),
                                          radius_px=t.r_eff_px, options=opts)  # fmt: skip
                err.append(100 * (m.r_eff_px / t.r_eff_px - 1) if m.ok else math.nan)
            e = np.array(err)
            # A linearised frame sometimes gives a gross miss (an inner crossing, -10 to
            # -35 %: the thresholds were not made for linear frames); counted, not pooled.
            gross = int(np.sum(np.abs(e) > 5.0))
            e = np.where(np.abs(e) > 5.0, np.nan, e)
            rows.append(dict(scene=name, family=sc.family, size=f"{sc.width}x{sc.height}",
                             variant=var, gamma=sc.gamma, psf_px=sc.psf_px,
                             sharpen=sc.sharpen, n=int(np.isfinite(e).sum()), gross=gross,
                             signed_median_pct=float(np.nanmedian(e)),
                             abs_median_pct=float(np.nanmedian(np.abs(e)))))  # fmt: skip
        r = [x for x in rows if x["scene"] == name]
        print(f"{name:28s}", "  ".join(f"{x['variant']} {x['signed_median_pct']:+.3f}" for x in r),
              flush=True)  # fmt: skip
    return pd.DataFrame(rows)


def _single_frame(sc: rt.Scene, t: float, fit_profile: bool):
    rng = np.random.default_rng(sc.seed)
    h, w = sc.height, sc.width
    tip, ndir = rt.needle_geometry(sc)
    needle = rt.needle_field(h, w, tip, ndir, sc.needle_half_px * sc.scale)
    illum = rt.illumination(sc, rng)
    rough = rt.roughness(np.random.default_rng(sc.seed + 3), sc.rough_rms)
    kernel = rt.pillbox(sc.psf_px)

    def shot(T):
        lin = cv2.filter2D(illum * T * needle, -1, kernel, borderType=cv2.BORDER_REFLECT)
        return rt.expose(lin, sc, rng, 1.0)

    bg = np.mean([shot(np.ones((h, w))) for _ in range(6)], axis=0)
    ol = rt.Outline(sc, t, rough, tip, ndir)
    frame = shot(rt.render_bubble(ol, sc.lens, h, w))
    _, _, r_eff = ol.truth()
    m = segment.measure_frame(frame, segment.build_background(bg, n_frames=6),
                              centre_xy_px=(ol.cx, ol.cy), radius_px=r_eff,
                              options=segment.SegmentOptions(fit_edge_profile=fit_profile))  # fmt: skip
    return r_eff, (100 * (m.r_eff_px / r_eff - 1) if m.ok else math.nan), m.edge_width_px


def single_part() -> pd.DataFrame:
    lenses = {"thick": {}, "thick_sharpened": {"sharpen": 0.6},
              "thick_defocus": {"psf_px": 3.0}, "thin": {"lens": "thin"}}  # fmt: skip
    rows = []
    for lens, kw in lenses.items():
        for size in (640, 1920):
            for gamma in (2.2, 1.0):
                sc = replace(rt.Scene(family=lens, seed=1, **kw), gamma=gamma)
                if size == 1920:
                    sc = replace(sc, width=1920, height=1080, um_per_px=20.0 / 3,
                                 psf_px=sc.psf_px * 2, r0_px=sc.r0_px * 3,
                                 r1_px=sc.r1_px * 3, full_well=6000.0)  # fmt: skip
                for t in (5, 15, 30):
                    for fit_profile in (True, False):
                        r_eff, err, width = _single_frame(sc, t, fit_profile)
                        rows.append(dict(lens=lens, size=f"{sc.width}x{sc.height}", gamma=gamma,
                                         psf_px=sc.psf_px, t=t, r_eff_px=r_eff,
                                         fit_edge_profile=fit_profile, err_pct=err,
                                         edge_width_px=width))  # fmt: skip
                r = pd.DataFrame(rows[-6:])
                on, off = r[r.fit_edge_profile], r[~r.fit_edge_profile]
                print(
                    f"{lens:16s} {sc.width} gamma {gamma}: R "
                    + " ".join(f"{v:.0f}" for v in on.r_eff_px)
                    + "  err % (profile on) "
                    + " ".join(f"{v:+.3f}" for v in on.err_pct)
                    + "  (off) "
                    + " ".join(f"{v:+.3f}" for v in off.err_pct),
                    flush=True,
                )
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", default="", help="folder of bench_vision_redteam.py --keep")
    ap.add_argument("--scenes", default=SCENES, help="comma-separated scene names")
    ap.add_argument("--every", type=int, default=4, help="every n-th growth frame")
    ap.add_argument("--single-only", action="store_true", help="only part 2")
    args = ap.parse_args()
    rt.OUT.mkdir(parents=True, exist_ok=True)
    if args.keep and not args.single_only:
        table = movie_part(Path(args.keep), args.scenes.split(","), args.every)
        table.to_csv(rt.OUT / "vision_edge_bias.csv", index=False)
        piv = table.pivot_table(index=["size", "scene"], columns="variant",
                                values="signed_median_pct")  # fmt: skip
        print(piv[list(VARIANTS)].round(3).to_string())
        print(table.groupby(["size", "variant"]).abs_median_pct.median().unstack().round(3))
    single_part().to_csv(rt.OUT / "vision_edge_bias_single.csv", index=False)


if __name__ == "__main__":
    main()
