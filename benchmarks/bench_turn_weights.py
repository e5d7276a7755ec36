"""Vertex-focused model averaging for split_cubic: weighting rules on the same candidates.

``split_cubic`` (``cavrheo.aspect_turn``) fits ~30 candidates (zero-slope polynomials on
four time axes, two power laws) in its final window and averages their vertices. The
window does not depend on the averaging rule (the AICc-best candidate's residuals cut
it), so every rule can be scored on the same final-window candidates: each curve of
``turn_families`` is run once, its candidates (shape, axis, vertex, RSS, RSS'' in the
vertex, parameter count) are recorded, and each rule's vertex is recomputed from them.
Rules (``se_i^2 = 2 sigma^2 / RSS''_i``, the candidate's own vertex variance):

* ``bic``: weights ``exp(-BIC_i / 2)`` (main's code before the sixth pass);
* ``aicc``: ``exp(-AICc_i / 2)`` (before the fifth pass);
* ``bic_prec<alpha>``: ``exp(-BIC_i / 2) / se_i^(2 alpha)``; alpha 1 is the code's rule;
* ``fic_*``: a focused information criterion (Claeskens and Hjort 2003), the vertex MSE
  of each candidate estimated as ``max(0, (t_i - t_w)^2 - (se_w^2 - se_i^2)) + se_i^2``
  against the widest candidate ``t_w`` on its axis (the split cubic; the power law plus a
  line for the power laws): ``fic_min`` the least FIC; ``fic_bic6`` the least FIC among
  the candidates within 6 BIC units of the best; ``fic_axis`` the least FIC per axis,
  the axes weighted by their widest candidate's BIC; ``fic_smooth`` BIC weights times
  ``exp(-FIC_i / se_min^2)``;
* ``inv_mse``: BIC weights over ``max(se_i^2, (t_i - t_bic)^2)``, the bias against the
  BIC average (an estimated-MSE weighting).

Writes ``results/benchmarks/turn_weights.csv`` (per family, noise and rule: p95, median)
and prints the pooled p95 and the families with p95 <= 1 frame::

    python benchmarks/bench_turn_weights.py --curves 200

``--reuse`` scores the recorded candidates again (``turn_weights_candidates.pkl``).
"""

from __future__ import annotations

import argparse
import pathlib
import pickle
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import turn_families as tf  # noqa: E402

from cavrheo import aspect_turn as at  # noqa: E402

OUT = pathlib.Path("results/benchmarks")
NOISES = (0.0005, 0.001, 0.002, 0.005, 0.01)
TEN = ("demo_parabola", "log_parabola", "asymmetric_power", "cubic", "drift_linear",
       "drift_log", "gaps_random", "gaps_runs", "outliers", "log_split_parabola")  # fmt: skip
WIDE = "Ld2Rd2Ld3Rd3"


def record(families, curves: int) -> list[dict]:
    """Final-window candidates of split_cubic per curve (hooks on the module's fits)."""
    names, calls = {}, []
    split, power, drift, average = (
        at._split_profile, at._power_profile, at._power_drift_profile, at._model_average
    )  # fmt: skip

    def named(fun, name):
        def wrapped(*args):
            out = fun(*args)
            if out is not None:
                names[id(out)] = name(*args)
            return out

        return wrapped

    at._split_profile = named(split, lambda u, y, c, shape, off=None: ("".join(shape), off))
    at._power_profile = named(power, lambda u, y, c, off=None: ("pow", off))
    at._power_drift_profile = named(drift, lambda u, y, c: ("powdrift", None))

    def kept(fits, sigma):
        out = average(fits, sigma)
        cands = [(*names.get(id(f[1]), ("?", None)), f[0], *f[1][:3], f[2]) for f in fits]
        calls.append((cands, out[0], sigma, fits[0][1][4].size))
        return out

    at._model_average = kept
    rows = []
    try:
        for fam in families:
            fi = tf.FAMILIES.index(fam)
            for s in range(curves):
                noise = NOISES[s % len(NOISES)]
                t, ar, kind, truth_ms = tf.draw(fam, np.random.default_rng([s, 99, fi]), noise)
                calls.clear()
                turn = at.ar_turn(t, ar)
                row = dict(family=fam, seed=s, noise=noise, kind=turn.kind)
                if turn.kind == "minimum":
                    u_t = (turn.t_ms - t[0] * 1e3) / tf.FRAME_MS
                    final = [c for c in calls if abs(c[1] - u_t) < 1e-9]
                    if final:
                        cands, _, sigma, n = final[-1]
                        row.update(truth=(truth_ms - t[0] * 1e3) / tf.FRAME_MS, cands=cands,
                                   sigma=sigma, n=n, se=turn.t_se_ms / tf.FRAME_MS)  # fmt: skip
                rows.append(row)
    finally:
        at._split_profile, at._power_profile, at._power_drift_profile = split, power, drift
        at._model_average = average
    return rows


def _table(row: dict) -> pd.DataFrame:
    d = pd.DataFrame(row["cands"], columns=["shp", "off", "aicc", "tm", "rss", "curv", "k"])
    n = row["n"]
    d["axis"] = d["off"].astype(float).fillna(0.0)
    d["bic"] = n * np.log(d["rss"] / n) + (d["k"] + 1) * np.log(n)
    d["v"] = row["sigma"] ** 2 * 2.0 / d["curv"]
    return d[np.isfinite(d["aicc"]) & (d["curv"] > 0) & np.isfinite(d["bic"])]


def _avg(t, logw) -> float:
    w = np.exp(logw - logw.max())
    return float(w @ t / w.sum())


def _fic(d: pd.DataFrame) -> pd.DataFrame:
    out = []
    for _, g in d.groupby("axis"):
        powers = g["shp"].isin(["pow", "powdrift"])
        for part, wide in ((g[~powers], WIDE), (g[powers], "powdrift")):
            w = part[part["shp"] == wide]
            if not len(part):
                continue
            if len(w):
                tw, vw = float(w["tm"].iloc[0]), float(w["v"].iloc[0])
                b2 = np.maximum((part["tm"] - tw) ** 2 - np.maximum(vw - part["v"], 0.0), 0.0)
                out.append(part.assign(fic=b2 + part["v"], wide_bic=float(w["bic"].iloc[0])))
            else:
                out.append(part.assign(fic=part["v"], wide_bic=part["bic"]))
    return pd.concat(out)


def _rules() -> dict:
    def prec(alpha):
        return lambda d: _avg(
            d["tm"].values, -0.5 * d["bic"].values - alpha * np.log(d["v"].values)
        )

    def fic_min(d):
        f = _fic(d)
        return float(f["tm"].values[np.argmin(f["fic"].values)])

    def fic_bic6(d):
        f = _fic(d)
        f = f[f["bic"] <= f["bic"].min() + 6.0]
        return float(f["tm"].values[np.argmin(f["fic"].values)])

    def fic_axis(d):
        f = _fic(d)
        f["grp"] = f["axis"].astype(str) + f["shp"].isin(["pow", "powdrift"]).astype(str)
        picks = f.loc[f.groupby("grp")["fic"].idxmin()]
        return _avg(picks["tm"].values, -0.5 * picks["wide_bic"].values)

    def fic_smooth(d):
        f = _fic(d)
        return _avg(f["tm"].values, -0.5 * f["bic"].values - f["fic"].values / f["v"].min())

    def inv_mse(d):
        t, lw, v = d["tm"].values, -0.5 * d["bic"].values, d["v"].values
        return _avg(t, lw - np.log(np.maximum(v, (t - _avg(t, lw)) ** 2)))

    rules = {"bic": prec(0.0), "aicc": lambda d: _avg(d["tm"].values, -0.5 * d["aicc"].values)}
    rules.update({f"bic_prec{a:g}": prec(a) for a in (0.5, 1.0, 1.5, 2.0)})
    rules.update(fic_min=fic_min, fic_bic6=fic_bic6, fic_axis=fic_axis, fic_smooth=fic_smooth,
                 inv_mse=inv_mse)  # fmt: skip
    return rules


def coverage(rows: list[dict]) -> pd.DataFrame:
    """Share of |error| <= 1.96 se of the recorded run (``se``) and, approximately, of the
    precision-weighted rule: its unconditional se (BIC weights around its vertex) with the
    recorded run's window part (``se^2`` minus the recorded rule's unconditional
    variance) carried over; the window part is a refit that this replay does not make."""
    out = []
    for row in rows:
        if row.get("cands") is None or "se" not in row:
            continue
        d = _table(row)
        t, v = d["tm"].values, d["v"].values
        b = np.exp(-0.5 * (d["bic"].values - d["bic"].min()))
        b /= b.sum()
        t_rec, t_new = float(b @ t), _rules()["bic_prec1"](d)
        window = max(row["se"] ** 2 - b @ (v + (t - t_rec) ** 2), 0.0)
        se_new = float(np.sqrt(b @ (v + (t - t_new) ** 2) + window))
        out.append(dict(family=row["family"], noise=row["noise"],
                        recorded=abs(t_rec - row["truth"]) <= 1.96 * row["se"],
                        bic_prec1=abs(t_new - row["truth"]) <= 1.96 * se_new))  # fmt: skip
    return pd.DataFrame(out)


def score(rows: list[dict]) -> pd.DataFrame:
    rules, out = _rules(), []
    for row in rows:
        if row.get("cands") is None:
            continue
        d = _table(row)
        for name, rule in rules.items():
            err = rule(d) - row["truth"]
            out.append(dict(family=row["family"], noise=row["noise"], rule=name, error_frames=err))
    return pd.DataFrame(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=200, help="curves per family")
    parser.add_argument("--families", nargs="+", default=list(tf.MINIMUM_FAMILIES))
    parser.add_argument("--reuse", action="store_true", help="score the recorded candidates")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    cache = OUT / "turn_weights_candidates.pkl"
    if args.reuse and cache.exists():
        rows = pickle.loads(cache.read_bytes())
    else:
        rows = record(args.families, args.curves)
        cache.write_bytes(pickle.dumps(rows))
    df = score(rows)

    def p95(e):
        return float(np.nanpercentile(np.abs(e), 95))

    g = df.groupby(["family", "noise", "rule"])["error_frames"]
    summary = pd.DataFrame({"p95_abs_frames": g.apply(p95), "bias_frames": g.median()})
    summary.reset_index().to_csv(OUT / "turn_weights.csv", index=False, float_format="%.4g")
    order = list(_rules())
    ten = summary.reset_index()
    ten = ten[ten["family"].isin(TEN)]
    with pd.option_context("display.width", 250, "display.max_rows", 500):
        print("pooled p95 over the ten families (frames)")
        pooled = df[df["family"].isin(TEN)].groupby(["noise", "rule"])["error_frames"].apply(p95)
        print(pooled.unstack()[order].round(2).to_string())
        print("families of ten with p95 <= 1 frame")
        counts = (ten["p95_abs_frames"] <= 1.0).groupby([ten["noise"], ten["rule"]]).sum()
        print(counts.unstack()[order].to_string())
        print(summary["p95_abs_frames"].unstack()[order].round(2).to_string())
        cov = coverage(rows)
        if len(cov):
            print("se coverage_95 over the ten families (bic_prec1: approximate)")
            ten_cov = cov[cov["family"].isin(TEN)]
            print(ten_cov.groupby("noise")[["recorded", "bic_prec1"]].mean().round(3).T.to_string())


if __name__ == "__main__":
    main()
