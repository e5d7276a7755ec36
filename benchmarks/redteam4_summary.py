"""Pooled lines of bench_vision_redteam4.py runs, from their CSVs (results/benchmarks/).

python benchmarks/redteam4_summary.py _main _main_linear _fix
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


def pooled(tag: str) -> None:
    s = pd.read_csv(OUT / f"redteam4_samples{tag}.csv")
    f = pd.read_csv(OUT / f"redteam4_frames{tag}.csv")
    f["b_px"] = f.r_eff_true_px / np.sqrt(f.ar_true.fillna(f.ar_moment_true))
    for (size, style), ss in s.groupby(["size", "style"]):
        fr = f[f.scene.isin(ss.scene)]
        ok = fr.r_eff_px.notna()
        e = fr.signed_pct[ok].abs()
        te = ss.turn_err.dropna().abs()
        print(f"{tag} {size} {style}: {len(ss)} movies, {len(fr)} growth frames, recall {ok.mean():.4f} "
              f"(b >= 9 px: {ok[fr.b_px >= 9].mean():.4f}), R_eff median {e.median():.3f} % p95 "
              f"{e.quantile(0.95):.3f} % signed {fr.signed_pct[ok].median():+.3f} %, AR median "
              f"{(fr.ar - fr.ar_true).abs().median():.4f}, FP detected {ss.fp_post.mean():.4f} "
              f"(max {ss.fp_post.max():.3f}), flagged {int(ss.flagged.sum())}, onset exact "
              f"{int((ss.onset_err == 0).sum())}, collapse exact {int((ss.collapse_err == 0).sum())}, "
              f"AR-min max {te.max():.2f} ({int((te <= 1).sum())}/{te.size} within 1)")  # fmt: skip
    lz = OUT / f"redteam4_laser{tag}.csv"
    if lz.exists():
        z = pd.read_csv(lz)
        sel = z[(z.r_true_px > 0) & (z.visible >= 0.3)]
        m = sel.r_px.notna()
        print(f"{tag} laser: {len(sel)} frames >= 30 % visible, measured {m.mean():.3f}, within 3 % "
              f"{(sel.err_pct[m].abs() <= 3).mean():.3f}, median {sel.err_pct[m].abs().median():.3f} % "
              f"max {sel.err_pct[m].abs().max():.3f} %")  # fmt: skip


if __name__ == "__main__":
    for t in sys.argv[1:]:
        pooled(t)
