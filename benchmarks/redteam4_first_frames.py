"""What redteam4's frames unsure for their size alone would measure without the floor.

python benchmarks/redteam4_first_frames.py /tmp/redteam4/m

Every 640x360 movie kept by bench_vision_redteam4.py (``--keep``) is segmented as the
workflow does (config/config.yaml ``segment:``); each frame whose measure is unsure with
"too small" among its reasons is measured again from the same start with
``min_semi_minor_px`` 0, and that measure is compared with the movie's truth CSV. Writes
results/benchmarks/redteam4_first_frames.csv (one row per such measure: path, reasons
without the floor, b, R_eff and its error, edge width, the blur's bias (s / b)^2; and
whether step 12d's image fit measured the frame: its error and stated sd).
"""

from __future__ import annotations

import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import pandas as pd
import yaml

import cavrheo.segment as S

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks"


def main(folder: Path) -> None:
    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    known = set(S.SegmentOptions.__dataclass_fields__)
    opts = {k: v for k, v in cfg["segment"].items() if k in known}
    measure, feed = S.measure_frame, S._MovieTracker.feed
    current, found = {"i": -1}, []

    def probed(frame, background, **kw):
        m = measure(frame, background, **kw)
        if m.reason and "too small" in m.reason:
            m0 = measure(
                frame,
                background,
                **{**kw, "options": replace(kw["options"], min_semi_minor_px=0.0)},
            )
            e = m0.ellipse
            s = m0.edge_width_px / 1.349
            found.append({"frame": current["i"], "path": kw.get("path", "cheap"), "ok_without_floor": m0.ok,
                          "reason_without_floor": m0.reason, "r_eff_px": m0.r_eff_px,
                          "b_px": e.b_px if e else math.nan, "edge_width_px": m0.edge_width_px,
                          "bias_bound": (s / e.b_px) ** 2 if e else math.nan,
                          "small_kept": m.small is not None})  # fmt: skip
        return m

    def fed(self, index, frame):
        current["i"] = index
        return feed(self, index, frame)

    S.measure_frame, S._MovieTracker.feed = probed, fed
    rows = []
    movies = sorted(p for p in folder.glob("*_640x360_*.*") if p.suffix in (".mp4", ".avi", ".mov"))
    with tempfile.TemporaryDirectory() as tmp:
        for mv in movies:
            name = mv.stem
            truth = pd.read_csv(folder / f"{name}_truth.csv").set_index("frame")
            found.clear()
            S.segment_sample(str(mv), fps=240.0, um_per_px=10.0, options=opts, overrides={},
                             frames_csv=Path(tmp) / f"{name}.csv", outlines_npz=Path(tmp) / f"{name}.npz",
                             qc_dir=Path(tmp) / f"{name}_qc")  # fmt: skip
            fr = pd.read_csv(Path(tmp) / f"{name}.csv").set_index("frame")
            for r in found:
                t = truth.loc[r["frame"]]
                row = fr.loc[r["frame"]]
                r.update(image_fit=row["method"] == "image-fit",
                         image_fit_err_pct=100 * (row["r_eff_mm"] / 0.01 / t.r_eff_px - 1)
                         if row["method"] == "image-fit" else math.nan,
                         image_fit_sd_pct=100 * row["r_eff_sd_mm"] / row["r_eff_mm"]
                         if row["method"] == "image-fit" else math.nan)  # fmt: skip
                r.update(scene=name, phase=t.phase, r_eff_true_px=t.r_eff_px,
                         err_pct=100 * (r["r_eff_px"] / t.r_eff_px - 1))  # fmt: skip
                rows.append(r)
    df = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    df.to_csv(OUT / "redteam4_first_frames.csv", index=False)
    with pd.option_context("display.width", 250, "display.max_colwidth", 60):
        print(df.round(3).to_string(index=False))
    ok = df[df.ok_without_floor & (df.phase == "growth")]
    print(f"{len(df)} measures too small; {len(ok)} growth-frame measures ok without the floor: |error| "
          f"median {ok.err_pct.abs().median():.2f} %, max {ok.err_pct.abs().max():.2f} %; bias bound "
          f"(s / b)^2 {df.bias_bound.min():.4f}-{df.bias_bound.max():.4f}; kept by step 12c {int(df.small_kept.sum())}")  # fmt: skip
    fit = df[df.image_fit & (df.phase == "growth")]
    print(f"measured by the image fit (step 12d): {len(fit)} of {int((df.phase == 'growth').sum())} growth-frame "
          f"measures; |error| median {fit.image_fit_err_pct.abs().median():.2f} %, max "
          f"{fit.image_fit_err_pct.abs().max():.2f} %; stated sd {fit.image_fit_sd_pct.min():.2f}-"
          f"{fit.image_fit_sd_pct.max():.2f} %")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/tmp/redteam4/m"))
