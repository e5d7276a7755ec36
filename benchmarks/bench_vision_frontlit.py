"""Front-lit bubbles the redteam5 generator does not make: does the movie decide its polarity?

A sixth scene generator (front-lit only; written for the twelfth session's ``frontlit``
task, sharing no rendering code with ``cavrheo.synth``, the families bench or redteam 1-5).
Front light: the gel is dim, the bubble's rim a bright specular ring on the outline, its
interior grey (darker or brighter than the gel). How a frame is drawn, differently from
redteam5 (analytic edges): **supersampled** 4 x 4 per pixel on a crop about the bubble,
the rim given as a profile in the normalised radius u = |x| (ellipse frame), flat-topped
(``flat``) or peaked at the outline and falling inward as a Gaussian (``peak``); a static
gel texture (low-pass noise, ``texture`` sd), a mild vignette, a Gaussian PSF, shot and
read noise in light, the BT.709 OETF (tagged), phone sharpening (unsharp 0.5 at 1 px),
libx264 CRF 20 (yuv420p) through imageio-ffmpeg's ffmpeg. The needle is a dark bar from
the top whose tip the bubble grows around.

Truth per frame (CSV beside each movie): R_eff = 2A/P of the rendered ellipse (A = pi a b,
P by Ramanujan's second formula), the AR law, the centre. Movies: 12 pre-roll frames, 36
growth frames, 12 after the bubble is gone; 240 fps.

Each movie is run through ``segment_sample`` with ``bright_bubble`` false, auto and true
(``--modes``); per movie and mode: recall, R_eff error median / p95 / signed median,
status, reason, and the side JSON's ``polarity`` (inverted, the rim check's verdict).

``--corpus`` instead runs every movie kept by earlier sessions (:data:`CORPUS`: redteam5,
redteam4, the polarity bench's demo / families / redteam1-3 movies incl. the dark-field
``*_inv`` ones, the demo's 1080p clip, and this bench's own) through ``segment_movie`` on
the decoded frames with each mode and the setting the movie's known lighting needs (by
its name: front-lit, dark field or transmitted), and records the rim check's verdict, the
polarity used, whether it is right, and whether the frames table is identical to the
right setting's.

Outputs (results/benchmarks/): ``frontlit_samples{tag}.csv``, ``frontlit{tag}.png``;
``--corpus``: ``frontlit_corpus{tag}.csv``, ``frontlit_corpus_tally{tag}.csv``.
Exact commands in docs/notes/vision.md (twelfth session, frontlit).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import imageio_ffmpeg
import matplotlib
import numpy as np
import pandas as pd

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks"
FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
PRE, GROW, POST = 12, 36, 12
FPS = 240.0
SS = 4  # supersampling per axis


@dataclass(frozen=True)
class Scene:
    name: str
    seed: int
    width: int = 640
    height: int = 360
    gel: float = 0.32  # gel light, fraction of full scale
    rim: float = 2.2  # rim light / gel light (peak)
    rim_w: float = 0.07  # rim width, fraction of R (at least rim_min_px)
    rim_min_px: float = 1.8
    rim_shape: str = "flat"  # flat | peak
    interior: float = 0.85  # interior light / gel light
    texture: float = 0.0  # static gel texture, sd (relative)
    psf_px: float = 0.9  # at 640x360 (scaled with the height)
    crf: int = 20

    @property
    def k(self) -> float:
        return self.height / 360.0

    @property
    def tag(self) -> str:
        return f"{self.name}_{self.width}x{self.height}_{self.seed}"


def scenes(big: bool) -> list[Scene]:
    out = [
        Scene("thin_rim", 6000, rim=2.0, rim_w=0.035, rim_min_px=1.2, interior=0.8),
        Scene("wide_peak_rim", 6010, rim=1.9, rim_w=0.16, rim_shape="peak", interior=0.9),
        Scene("faint_rim", 6020, rim=1.35, rim_w=0.08, interior=0.8),
        Scene("textured_gel", 6030, rim=2.2, rim_w=0.06, texture=0.04, interior=0.85),
        Scene("saturated_rim", 6040, gel=0.5, rim=2.6, rim_w=0.08, interior=0.9),
        Scene("dark_interior", 6050, rim=1.6, rim_w=0.08, interior=0.45),
        Scene("bright_interior", 6060, rim=2.2, rim_w=0.07, interior=1.05),
    ]
    if big:
        out += [
            Scene("textured_gel", 6930, 1920, 1080, rim=2.2, rim_w=0.06, texture=0.04, crf=22),
            Scene("thin_rim", 6900, 1920, 1080, rim=2.0, rim_w=0.035, rim_min_px=1.2,
                  interior=0.8, crf=22),
        ]  # fmt: skip
    return out


def radius_px(sc: Scene, t: float) -> float:
    r0, r1 = 7.0 * sc.k, 80.0 * sc.k
    return r0 + (r1 - r0) * (t / (t + 12.0)) ** 0.85


def aspect(t: float) -> float:
    return 1.04 + 0.3 * math.exp(-t / 6.0) + 0.005 * t


def bt709(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0, 1)
    return np.where(x < 0.018, 4.5 * x, 1.099 * np.power(x, 0.45) - 0.099)


def ramanujan(a: float, b: float) -> float:
    h = ((a - b) / (a + b)) ** 2
    return math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))


class Renderer:
    def __init__(self, sc: Scene) -> None:
        self.sc = sc
        self.rng = np.random.default_rng(sc.seed)
        h, w, k = sc.height, sc.width, sc.k
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
        rr = np.hypot((xx - w / 2) / w, (yy - h / 2) / h)
        self.bg = 1.0 - 0.25 * rr**2  # mild vignette
        if sc.texture > 0:
            tex = cv2.GaussianBlur(self.rng.normal(0, 1, (h, w)), (0, 0), 2.5 * k)
            self.bg *= 1 + sc.texture * tex / tex.std()
        self.tip = np.array([0.48 * w, 0.40 * h])
        half = 4.5 * k
        self.needle = np.clip(half + 0.5 - np.abs(xx - self.tip[0]), 0, 1) * (yy <= self.tip[1])
        self.angle = 0.35 + self.rng.uniform(-0.2, 0.2)

    def bubble(self, t: float):
        """(transmission crop, box, truth) of the bubble at growth time t (frames)."""
        sc, k = self.sc, self.sc.k
        R, ar = radius_px(sc, t), aspect(t)
        a, b = R * math.sqrt(ar), R / math.sqrt(ar)
        c = self.tip + np.array([0.0, 0.8 * R])
        ext = a + 6 * k
        i0, i1 = max(int(c[0] - ext), 0), min(int(c[0] + ext) + 2, sc.width)
        j0, j1 = max(int(c[1] - ext), 0), min(int(c[1] + ext) + 2, sc.height)
        sub = (np.arange(SS) + 0.5) / SS - 0.5
        ys = (np.arange(j0, j1)[:, None] + sub[None, :]).ravel()
        xs = (np.arange(i0, i1)[:, None] + sub[None, :]).ravel()
        Y, X = np.meshgrid(ys, xs, indexing="ij")
        ca, sa = math.cos(self.angle), math.sin(self.angle)
        dx, dy = X - c[0], Y - c[1]
        u = np.hypot((dx * ca + dy * sa) / a, (-dx * sa + dy * ca) / b)
        w_u = max(sc.rim_w, sc.rim_min_px / R)
        if sc.rim_shape == "peak":
            rim = 1 + (sc.rim - 1) * np.exp(-0.5 * ((1 - u) / (0.5 * w_u)) ** 2)
            val = sc.interior + (rim - 1) * (u > 1 - 3 * w_u)
        else:
            val = np.where(u > 1 - w_u, sc.rim, sc.interior)
        # an off-centre highlight inside
        hx, hy = c[0] - 0.3 * R, c[1] - 0.3 * R
        val = val + 0.6 * np.exp(-((X - hx) ** 2 + (Y - hy) ** 2) / (2 * (0.06 * R + k) ** 2))
        T = np.where(u <= 1, val, 1.0)
        T = T.reshape(j1 - j0, SS, i1 - i0, SS).mean(axis=(1, 3))
        area, perim = math.pi * a * b, ramanujan(a, b)
        truth = dict(r_eff_px=2 * area / perim, ar=max(a, b) / min(a, b), cx=c[0], cy=c[1])
        return T, (j0, j1, i0, i1), truth

    def frames(self):
        sc, rng = self.sc, self.rng
        for i in range(PRE + GROW + POST):
            T = np.ones((sc.height, sc.width))
            truth = dict(
                frame=i, phase="pre" if i < PRE else "growth" if i < PRE + GROW else "post"
            )
            if PRE <= i < PRE + GROW:
                lay, box, tr = self.bubble(float(i - PRE))
                T[box[0] : box[1], box[2] : box[3]] = lay
                truth.update(tr)
            T = T * (1 - self.needle) + 0.12 * self.needle
            L = cv2.GaussianBlur(sc.gel * self.bg * T, (0, 0), sc.psf_px * sc.k)
            fw = 2000.0
            e = np.clip(L, 0, None) * fw
            L = (e + rng.normal(0, 1, e.shape) * np.sqrt(e)) / fw + rng.normal(0, 0.002, e.shape)
            V = bt709(L).astype(np.float32)
            V = np.clip(V + 0.5 * (V - cv2.GaussianBlur(V, (0, 0), 1.0 * sc.k)), 0, 1)
            yield V, truth


def make_movie(sc: Scene, folder: Path, reuse: bool) -> tuple[Path, pd.DataFrame]:
    folder.mkdir(parents=True, exist_ok=True)
    path, tpath = folder / f"{sc.tag}.mp4", folder / f"{sc.tag}_truth.csv"
    if reuse and path.exists() and tpath.exists():
        return path, pd.read_csv(tpath)
    truths = []
    cmd = [FFMPEG, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray",
           "-s", f"{sc.width}x{sc.height}", "-framerate", f"{FPS:g}", "-i", "-",
           "-vf", "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p,setparams="
           "color_trc=bt709:color_primaries=bt709:colorspace=bt709:range=tv",
           "-c:v", "libx264", "-crf", str(sc.crf), "-preset", "medium", str(path)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    for img, tr in Renderer(sc).frames():
        proc.stdin.write(np.round(img * 255).astype(np.uint8).tobytes())
        truths.append(tr)
    proc.stdin.close()
    if proc.wait() != 0:
        raise RuntimeError(f"ffmpeg failed on {path}")
    truth = pd.DataFrame(truths)
    truth.to_csv(tpath, index=False)
    return path, truth


def run(path: Path, truth: pd.DataFrame, mode, work: Path, px_um: float = 8.0) -> dict:
    from cavrheo.segment import segment_sample

    stem = f"{path.stem}_{mode}"
    meta = segment_sample(str(path), fps=FPS, um_per_px=px_um, options={"bright_bubble": mode},
                          overrides={}, frames_csv=work / f"{stem}.csv",
                          outlines_npz=work / f"{stem}.npz", qc_dir=work / f"{stem}_qc")  # fmt: skip
    f = pd.read_csv(work / f"{stem}.csv").set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    r = f["r_eff_mm"].reindex(g.index) * 1000.0 / px_um
    signed = (r / g.r_eff_px - 1) * 100
    ok = r.notna()
    pol = meta.get("polarity", {})
    rim = pol.get("rim_check", {})
    return {
        "recall": float(ok.mean()),
        "r_eff_median_pct": float(signed[ok].abs().median()) if ok.any() else math.nan,
        "r_eff_p95_pct": float(signed[ok].abs().quantile(0.95)) if ok.any() else math.nan,
        "signed_median_pct": float(signed[ok].median()) if ok.any() else math.nan,
        "status": meta["status"], "reason": str(meta.get("reason", ""))[:160],
        "inverted": pol.get("inverted"), "rim_verdict": rim.get("verdict", ""),
        "rim_frames": f"{rim.get('n_front', '')}/{rim.get('n_checked', '')}",
        "polarity_json": json.dumps(pol)[:400],
    }  # fmt: skip


CORPUS = (  # kept movies of earlier sessions (folder, glob)
    ("/tmp/redteam5/m", "*.m*"),
    ("/tmp/redteam4/m", "*.m*"),
    ("/tmp/redteam4/m", "*.avi"),
    ("/tmp/polarity/m/demo", "*.mp4"),
    ("/tmp/polarity/m/families", "*.mp4"),
    ("/tmp/polarity/m/redteam1", "*.m*"),
    ("/tmp/polarity/m/redteam2", "*.m*"),
    ("/tmp/polarity/m/redteam2", "*.avi"),
    ("/tmp/polarity/m/redteam3", "*.m*"),
    ("/tmp/lead9", "clip_E8000.mp4"),
    ("/tmp/frontlit/fl", "*.mp4"),
)


def known_polarity(path: Path) -> str:
    """front (front-lit), dark (dark field) or transmitted, from the generator's name."""
    name = path.name
    if (
        "frontlit" in str(path.parent)
        or name.startswith("frontlit_")
        or (name.startswith("needle_tilt_shadow_1920x1080"))
    ):
        return "front"
    if "_inv" in name or name.startswith("bright_"):
        return "dark"
    return "transmitted"


def corpus(modes, tag: str, only: str) -> None:
    """Every kept movie with each mode: the rim check's verdict, the polarity used, and
    whether that is the right one for the movie's known lighting."""
    from cavrheo.segment import segment_movie
    from cavrheo.video import iter_frames

    paths = []
    for folder, pattern in CORPUS:
        paths += sorted(p for p in Path(folder).glob(pattern) if "_truth" not in p.name)
    if only:
        paths = [p for p in paths if any(k in str(p) for k in only.split(","))]
    rows = []
    for path in paths:
        try:
            frames = list(iter_frames(str(path)))
        except Exception as err:  # noqa: BLE001  (a benchmark records, never stops)
            print(f"{path}: {err}", flush=True)
            continue
        known = known_polarity(path)
        right_mode = known != "transmitted"  # the setting this lighting needs
        runs = list(modes) + ([right_mode] if right_mode not in modes else [])
        tables = {}
        for mode in runs:
            t0 = time.process_time()
            res = segment_movie(frames, fps=FPS, um_per_px=8.0, options={"bright_bubble": mode})
            cpu = time.process_time() - t0
            pol = res.polarity
            rim = pol.get("rim_check", {})
            first = pol.get("rim_check_first", {})
            inverted = bool(pol.get("inverted"))
            right = inverted == (known in ("front", "dark"))
            flagged = "bright_bubble:" in res.reason
            det = res.frames["r_eff_mm"].notna().sum() if res.frames is not None else 0
            tables[str(mode)] = res.frames
            row = {
                "movie": str(path), "known": known, "mode": str(mode).lower(),
                "inverted": inverted, "right": right, "flagged": flagged,
                "restarted": "restarted" in pol, "verdict": rim.get("verdict", ""),
                "n_front": rim.get("n_front", 0), "n_checked": rim.get("n_checked", 0),
                "excess": rim.get("excess", math.nan), "departure": rim.get("departure", math.nan),
                "threshold": rim.get("threshold", math.nan),
                "first_excess": first.get("excess", math.nan),
                "first_departure": first.get("departure", math.nan),
                "onset": res.onset_frame, "measured": int(det), "ok": res.ok,
                "reason": res.reason[:120], "cpu_s": round(cpu, 3),
            }  # fmt: skip
            rows.append(row)
            print(f"{path.name:48s} {known:11s} {row['mode']:5s} inv {inverted!s:5s} "
                  f"{'RIGHT' if right else 'wrong'} flag {flagged!s:5s} rst {row['restarted']!s:5s} "
                  f"{row['verdict']:11s} {row['n_front']}/{row['n_checked']} ex {row['excess']:.3f} "
                  f"dep {row['departure']:.3f} thr {row['threshold']:.3f} on {row['onset']} "
                  f"meas {det} cpu {cpu:.2f}", flush=True)  # fmt: skip
        ref = tables[str(right_mode)]
        for mode, row in zip(runs, rows[-len(runs) :], strict=True):
            row["same_as_right"] = bool(tables[str(mode)].equals(ref))  # frames table
        print(f"    frames == {right_mode}'s: "
              + ", ".join(f"{r['mode']} {r['same_as_right']}" for r in rows[-len(runs) :]))  # fmt: skip
    tab = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    tab.to_csv(OUT / f"frontlit_corpus{tag}.csv", index=False)
    summary = tab.groupby(["known", "mode"]).agg(
        movies=("movie", "size"), right=("right", "sum"), flagged=("flagged", "sum"),
        restarted=("restarted", "sum"), same_as_right=("same_as_right", "sum"),
        front_verdicts=("verdict", lambda v: (v == "front-lit").sum()),
    )  # fmt: skip
    print(summary.to_string())
    summary.to_csv(OUT / f"frontlit_corpus_tally{tag}.csv")


def chart(tab: pd.DataFrame, path: Path, tag: str) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    modes = list(dict.fromkeys(tab["mode"]))
    names = list(dict.fromkeys(tab["scene"]))
    x = np.arange(len(names))
    wd = 0.8 / len(modes)
    for j, mode in enumerate(modes):
        s = tab[tab["mode"] == mode].set_index("scene").reindex(names)
        axes[0].bar(x + j * wd, s.recall, wd, label=str(mode))
        axes[1].bar(x + j * wd, np.minimum(s.r_eff_median_pct.fillna(0), 10), wd)
    axes[0].set_ylabel("recall")
    axes[0].legend(fontsize=7, title="bright_bubble")
    axes[1].axhline(0.3, color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("R_eff median |err| % (clip 10)")
    axes[1].set_xticks(x + 0.4 - wd / 2)
    axes[1].set_xticklabels(names, rotation=50, ha="right", fontsize=7)
    axes[0].set_title(f"frontlit{tag}: front-lit variants [non-demo]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", type=Path, default=Path("/tmp/frontlit/fl"))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--no-big", action="store_true")
    ap.add_argument("--modes", default="false,auto,true")
    ap.add_argument("--scenes", default="", help="comma-separated names (tags) subset")
    ap.add_argument("--tag", default="")
    ap.add_argument(
        "--corpus", action="store_true", help="the kept movies of earlier sessions (CORPUS) instead"
    )
    ap.add_argument("--only", default="", help="--corpus: paths containing any of these")
    args = ap.parse_args()
    modes = [{"false": False, "true": True}.get(m, m) for m in args.modes.split(",")]
    if args.corpus:
        return corpus(modes, args.tag, args.only)
    todo = scenes(not args.no_big)
    if args.scenes:
        pick = set(args.scenes.split(","))
        todo = [s for s in todo if s.name in pick or s.tag in pick]
    work = args.keep / f"work{args.tag}"
    work.mkdir(parents=True, exist_ok=True)
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for sc in todo:
        path, truth = make_movie(sc, args.keep, args.reuse)
        for mode in modes:
            row = {"scene": sc.tag, "mode": str(mode).lower(), **run(path, truth, mode, work)}
            rows.append(row)
            print(f"{sc.tag:32s} {row['mode']:5s} rec {row['recall']:.3f} med "
                  f"{row['r_eff_median_pct']:.3f} p95 {row['r_eff_p95_pct']:.3f} sg "
                  f"{row['signed_median_pct']:+.3f} inv {row['inverted']} rim {row['rim_verdict']} "
                  f"{row['rim_frames']} {row['status']} {row['reason'][:70]}", flush=True)  # fmt: skip
    tab = pd.DataFrame(rows)
    tab.to_csv(OUT / f"frontlit_samples{args.tag}.csv", index=False)
    chart(tab, OUT / f"frontlit{args.tag}.png", args.tag)


if __name__ == "__main__":
    sys.exit(main())
