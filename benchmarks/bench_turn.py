"""Accuracy and speed of the AR-turn estimators on curve families the demo does not make.

For every family of ``turn_families`` (minima: the demo's piecewise parabola, a parabola in
log-time, asymmetric powers, cubic minima, linear and log drifts, random gaps, runs of
missing frames, glitches; plateaus: exponential, stretched exponential, with gaps; none:
flat, rise only, a drift within the noise; and two no candidate was designed for, a
Gaussian dip on a sloped baseline and a falling logistic plus a rising power; the held-out
biexp_rise and linex_minimum) and AR noise
sd 0.0005, 0.001, 0.002, 0.005 and 0.01 in turn,
``--curves`` curves per family are drawn at 240 fps and analysed by
``cavrheo.aspect_turn.ar_turn`` with each method. Errors are in frames (turn time minus
the truth). Writes ``results/benchmarks/turn_families.csv`` (one row per family, method
and noise level, plus "all" noise rows), ``turn_speed_accuracy.png`` (CPU time per curve
against the p95 error over the minimum families, per noise level) and
``turn_family_errors.png`` (bias and p95 per family and method).

    python benchmarks/bench_turn.py --curves 200

Disjoint ``--families`` subsets can run in parallel, each with its own ``--out``; then
``--merge DIR1 DIR2 ...`` writes the summaries and charts of all of them to ``--out``.

"piecewise_parabola" is the vertex model used before; here it runs behind the new kind
test (the old rule's AICc comparison is gone), so its row measures the vertex model only.
Plateau and none families run the default method only (kind test and plateau time are
shared by all methods).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import turn_families as tf  # noqa: E402
import turn_oracle  # noqa: E402

from cavrheo import aspect_turn  # noqa: E402

ALL_FAMILIES = tf.FAMILIES
NOISES = (0.0005, 0.001, 0.002, 0.005, 0.01)
OUT = pathlib.Path("results/benchmarks")


def _load_baseline(path: str):
    """An older ``aspect_turn.py`` (e.g. ``git show main:src/cavrheo/aspect_turn.py``),
    run as method "baseline" (its default estimator) on the same curves, interleaved."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("aspect_turn_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _turn(method: str, t, ar, baseline):
    if method == "baseline":
        return baseline.ar_turn(t, ar)
    return aspect_turn.ar_turn(t, ar, method=method)


def _run(curves: int, methods: list[str], noises: tuple[float, ...], baseline=None) -> pd.DataFrame:
    rows = []
    for family in tf.FAMILIES:
        fi = ALL_FAMILIES.index(family)  # the seed follows the family, not the subset
        for s in range(curves):
            noise = noises[s % len(noises)]
            rng = np.random.default_rng([s, 99, fi])
            t, ar, kind, truth_ms, model, theta = tf.draw_model(family, rng, noise)
            common = {"family": family, "true_kind": kind, "noise_sd": noise, "n_frames": t.size}
            if model is not None:  # the bounds: the true family fitted, and its CRB
                t_ms = t * 1e3
                common["crb_frames"] = noise * turn_oracle.crb_sd(model, theta, t_ms) / tf.FRAME_MS
                start = time.process_time()
                got = turn_oracle.oracle_fit(model, theta, t_ms, ar, noise, family == "outliers")
                rows.append(
                    {**common, "method": "oracle_fit", "kind_right": True,
                     "error_frames": (got - truth_ms) / tf.FRAME_MS, "z": np.nan,
                     "se_frames": common["crb_frames"],
                     "cpu_ms": (time.process_time() - start) * 1e3}
                )  # fmt: skip
            # The kind test and the plateau time do not depend on the method: the other
            # families run the default method only.
            for method in methods if kind == "minimum" else methods[:1]:
                start = time.process_time()
                turn = _turn(method, t, ar, baseline)
                cpu = time.process_time() - start
                err = (turn.t_ms - truth_ms) / tf.FRAME_MS if turn.kind == kind else np.nan
                rows.append(
                    {
                        **common,
                        "method": method,
                        "kind_right": turn.kind == kind,
                        "error_frames": err,
                        "z": (turn.t_ms - truth_ms) / turn.t_se_ms,
                        "se_frames": turn.t_se_ms / tf.FRAME_MS,
                        "cpu_ms": cpu * 1e3,
                    }
                )
    return pd.DataFrame(rows)


def _summarise(df: pd.DataFrame) -> pd.DataFrame:
    def agg(g: pd.DataFrame) -> pd.Series:
        e = g["error_frames"].dropna()
        z = g["z"][np.isfinite(g["z"]) & g["kind_right"]]
        return pd.Series(
            {
                "n": len(g),
                "kind_accuracy": g["kind_right"].mean(),
                "bias_frames": e.median() if len(e) else np.nan,
                "p95_abs_frames": np.percentile(e.abs(), 95) if len(e) else np.nan,
                "max_abs_frames": e.abs().max() if len(e) else np.nan,
                "z_rms": float(np.sqrt(np.mean(z**2))) if len(z) else np.nan,
                # the reported se: p95 <= 1 frame needs a median se well below 0.5 frame
                "se_median_frames": g["se_frames"][g["kind_right"]].median(),
                # honesty of the reported se: share of |error| <= 1.96 se (0.95 if honest)
                "coverage_95": float(np.mean(e.abs() <= 1.96 * g.loc[e.index, "se_frames"]))
                if len(e)
                else np.nan,
                # Cramer-Rao p95 of the true family on the same curves (minimum families)
                "crb_p95_frames": turn_oracle.mixture_p95(g["crb_frames"])
                if "crb_frames" in g and g["crb_frames"].notna().any()
                else np.nan,
                "cpu_ms": g["cpu_ms"].mean(),
            }
        )

    keys = ["family", "true_kind", "method"]
    by_noise = df.groupby([*keys, "noise_sd"]).apply(agg, include_groups=False).reset_index()
    overall = df.groupby(keys).apply(agg, include_groups=False).reset_index()
    overall["noise_sd"] = "all"
    return pd.concat([by_noise, overall], ignore_index=True)


def _charts(df: pd.DataFrame, summary: pd.DataFrame, bounds: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(df["method"]))
    noises = sorted(df["noise_sd"].unique())
    minima = df[df["true_kind"] == "minimum"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for method in methods:
        m = minima[minima["method"] == method]
        xs, ys = [], []
        for noise in noises:
            e = m[m["noise_sd"] == noise]["error_frames"].dropna().abs()
            xs.append(m[m["noise_sd"] == noise]["cpu_ms"].mean())
            ys.append(np.percentile(e, 95) if len(e) else np.nan)
        ax.plot(xs, ys, "o-", label=method)
        for x, y, noise in zip(xs, ys, noises, strict=True):
            ax.annotate(f"{noise:g}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(1.0, color="grey", ls="--", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU per curve (ms)")
    ax.set_ylabel("p95 |turn error| over the minimum families (frames)")
    ax.set_title("AR turn: speed vs accuracy (labels: AR noise sd)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "turn_speed_accuracy.png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    _noise_chart(summary, methods, bounds)
    _family_chart(summary, methods)


def _noise_chart(summary: pd.DataFrame, methods: list[str], bounds: pd.DataFrame) -> None:
    """p95 against AR noise per minimum family: estimators, the oracle fit and the CRB.

    The information limit: the oracle (the true family fitted) and the Cramér-Rao p95 of
    the true family; the grey band starts at the noise where the Cramér-Rao p95 reaches
    1 frame (``turn_bounds.csv``), beyond which no estimator meets the goal on average."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary[(summary["true_kind"] == "minimum") & (summary["noise_sd"] != "all")].copy()
    rows["noise"] = rows["noise_sd"].astype(float)
    fams = [f for f in tf.FAMILIES if f in set(rows["family"])]
    ncol = 4
    fig, axes = plt.subplots(
        -(-len(fams) // ncol), ncol, figsize=(13, 3 * -(-len(fams) // ncol)), squeeze=False
    )
    for ax, fam in zip(axes.flat, fams, strict=False):
        f = rows[rows["family"] == fam]
        for method in methods:
            m = f[f["method"] == method].sort_values("noise")
            ax.plot(m["noise"], m["p95_abs_frames"], "o-", ms=3, label=method)
        crb = f[f["method"] == methods[0]].sort_values("noise")
        ax.plot(crb["noise"], crb["crb_p95_frames"], "k:", label="Cramér-Rao p95")
        ax.axhline(1.0, color="grey", ls="--", lw=0.8)
        limit = bounds[(bounds["family"] == fam) & (bounds["frames"] == "all")]
        if len(limit) and np.isfinite(limit["noise_for_crb_p95_1frame"].iloc[0]):
            ax.axvspan(limit["noise_for_crb_p95_1frame"].iloc[0], max(f["noise"].max(), 0.01) * 1.2,
                       color="grey", alpha=0.15, lw=0)  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(fam, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(fams) :]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6)
    fig.supxlabel("AR noise sd")
    fig.supylabel("p95 |turn error| (frames)")
    fig.suptitle(
        "AR turn p95 per family; grey: the true family's Cramér-Rao p95 exceeds 1 frame "
        "(the goal is beyond the information in the data)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(OUT / "turn_p95_vs_noise.png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def _bounds(df: pd.DataFrame) -> pd.DataFrame:
    """Per minimum family and frame-count bin: the AR noise sd at which the Cramér-Rao p95
    of the true family reaches 1 frame (it scales with the noise)."""
    one = df[df["method"] == "oracle_fit"].copy()
    one["unit_crb"] = one["crb_frames"] / one["noise_sd"]
    one["frames_bin"] = pd.cut(one["n_frames"], [0, 40, 60, 1000], labels=["<40", "40-59", ">=60"])
    rows = []
    for (fam, fbin), g in one.groupby(["family", "frames_bin"], observed=True):
        rows.append({"family": fam, "frames": fbin, "n": len(g),
                     "noise_for_crb_p95_1frame": 1.0 / turn_oracle.mixture_p95(g["unit_crb"])})  # fmt: skip
    for fam, g in one.groupby("family"):
        rows.append({"family": fam, "frames": "all", "n": len(g),
                     "noise_for_crb_p95_1frame": 1.0 / turn_oracle.mixture_p95(g["unit_crb"])})  # fmt: skip
    return pd.DataFrame(rows)


def _family_chart(summary: pd.DataFrame, methods: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = [f for f in tf.FAMILIES if f in set(summary["family"])]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    width = 0.8 / len(methods)
    allrows = summary[summary["noise_sd"] == "all"].set_index(["family", "method"])
    for j, method in enumerate(methods):
        x = np.arange(len(fams)) + (j - (len(methods) - 1) / 2) * width
        for ax, col in zip(axes, ("bias_frames", "p95_abs_frames"), strict=True):
            values = [
                allrows.loc[(f, method), col] if (f, method) in allrows.index else np.nan
                for f in fams
            ]
            ax.bar(x, values, width, label=method)
    axes[0].set_ylabel("median error (frames)")
    axes[1].set_ylabel("p95 |error| (frames)")
    for ax, lim in zip(axes, (0.5, 1.0), strict=True):
        ax.axhline(lim, color="grey", ls="--", lw=0.8)
        if lim == 0.5:
            ax.axhline(-lim, color="grey", ls="--", lw=0.8)
    axes[1].set_xticks(np.arange(len(fams)), fams, rotation=40, ha="right", fontsize=8)
    axes[0].legend(fontsize=8)
    axes[0].set_title("AR turn error per family, all noise levels (kind right only)")
    fig.tight_layout()
    fig.savefig(OUT / "turn_family_errors.png", dpi=120, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=200, help="curves per family")
    parser.add_argument("--methods", nargs="+", default=list(aspect_turn.TURN_METHODS))
    parser.add_argument("--noises", nargs="+", type=float, default=list(NOISES))
    parser.add_argument("--families", nargs="+", default=None, help="subset of the families")
    parser.add_argument(
        "--baseline", default=None, help="an older aspect_turn.py, run as method 'baseline'"
    )
    parser.add_argument(
        "--replot", action="store_true", help="redraw the family panels from the CSV only"
    )
    parser.add_argument("--out", default=str(OUT), help="output folder")
    parser.add_argument(
        "--merge",
        nargs="+",
        default=None,
        help="folders of runs on disjoint --families (run in parallel): merge their "
        "turn_curves.csv and write the summaries and charts to --out",
    )
    args = parser.parse_args()
    globals()["OUT"] = pathlib.Path(args.out)
    OUT.mkdir(parents=True, exist_ok=True)
    if args.merge:
        df = pd.concat([pd.read_csv(pathlib.Path(d) / "turn_curves.csv") for d in args.merge])
        _write(df.reset_index(drop=True))
        return
    if args.replot:
        summary = pd.read_csv(OUT / "turn_families.csv")
        summary["noise_sd"] = summary["noise_sd"].astype(str)
        _family_chart(summary, list(dict.fromkeys(summary["method"])))
        return
    if args.families:
        tf.FAMILIES = tuple(f for f in tf.FAMILIES if f in args.families)  # same seeds: by name
    baseline = _load_baseline(args.baseline) if args.baseline else None
    methods = args.methods + (["baseline"] if baseline else [])
    _write(_run(args.curves, methods, tuple(args.noises), baseline))


def _write(df: pd.DataFrame) -> None:
    """The per-curve CSV, the summaries, the bounds and the charts of one run."""
    df.to_csv(OUT / "turn_curves.csv", index=False, float_format="%.5g")
    summary = _summarise(df)
    summary.to_csv(OUT / "turn_families.csv", index=False, float_format="%.4g")
    bounds = _bounds(df)
    bounds.to_csv(OUT / "turn_bounds.csv", index=False, float_format="%.4g")
    _charts(df, summary, bounds)
    with pd.option_context("display.width", 200, "display.max_rows", 500):
        print(summary[summary["noise_sd"] == "all"].to_string(index=False))
        print(bounds.to_string(index=False))


if __name__ == "__main__":
    main()
