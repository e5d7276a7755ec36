"""Per-frame comparison of two redteam4 runs (``redteam4_frames{tag}.csv``): the growth frames
whose R_eff or quality differ, and recall / |R_eff error| over all growth frames and over
each movie's first growth frame.

python benchmarks/redteam4_compare_frames.py _tiny2_before _tiny2_final
"""

import sys

import pandas as pd

tb, ta = sys.argv[1], sys.argv[2]
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1] / "results" / "benchmarks"
b = pd.read_csv(ROOT / f"redteam4_frames{tb}.csv")
a = pd.read_csv(ROOT / f"redteam4_frames{ta}.csv")
m = b.merge(a, on=["scene", "frame"], suffixes=("_b", "_a"))
diff = m[
    ~((m.r_eff_px_b == m.r_eff_px_a) | (m.r_eff_px_b.isna() & m.r_eff_px_a.isna()))
    | (m.quality_b != m.quality_a)
]
print("growth frames", len(m), "differ", len(diff))
print(
    diff[
        [
            "scene",
            "frame",
            "r_eff_true_px_b",
            "r_eff_px_b",
            "r_eff_px_a",
            "signed_pct_a",
            "quality_b",
            "quality_a",
        ]
    ].to_string()
)
first = m.groupby("scene").frame.min()
ff = m[m.frame == m.scene.map(first)]
for tag, col in [("before", "b"), ("after", "a")]:
    s = m[f"signed_pct_{col}"].abs().dropna()
    f = ff[f"signed_pct_{col}"].abs().dropna()
    line = f"all |err| median {s.median():.3f} p95 {s.quantile(0.95):.3f} max {s.max():.2f}"
    first_line = f"| first frames measured {len(f)}/{len(ff)}"
    if len(f):
        first_line += f" |err| median {f.median():.2f} p95 {f.quantile(0.95):.2f} max {f.max():.2f}"
    print(tag, "recall", round(m[f"r_eff_px_{col}"].notna().mean(), 4), line, first_line)
