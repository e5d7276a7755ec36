"""Accuracy and speed of the AR-turn estimators on curve families the demo does not make.

For every family of ``turn_families`` (minima: the demo's piecewise parabola, a parabola in
log-time, asymmetric powers, cubic minima, linear and log drifts, random gaps, runs of
missing frames, glitches; plateaus: exponential, stretched exponential, with gaps; none:
flat, rise only, a drift within the noise) and AR noise sd 0.002, 0.005 and 0.01 in turn,
``--curves`` curves per family are drawn at 240 fps and analysed by
``cavrheo.aspect_turn.ar_turn`` with each method. Errors are in frames (turn time minus
the truth). Writes ``results/benchmarks/turn_families.csv`` (one row per family, method
and noise level, plus "all" noise rows), ``turn_speed_accuracy.png`` (CPU time per curve
against the p95 error over the minimum families, per noise level) and
``turn_family_errors.png`` (bias and p95 per family and method).

    python benchmarks/bench_turn.py --curves 200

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

from cavrheo import aspect_turn  # noqa: E402

NOISES = (0.002, 0.005, 0.01)
OUT = pathlib.Path("results/benchmarks")


def _run(curves: int, methods: list[str]) -> pd.DataFrame:
    rows = []
    for fi, family in enumerate(tf.FAMILIES):
        for s in range(curves):
            noise = NOISES[s % len(NOISES)]
            rng = np.random.default_rng([s, 99, fi])
            t, ar, kind, truth_ms = tf.draw(family, rng, noise)
            # The kind test and the plateau time do not depend on the method: the other
            # families run the default method only.
            for method in methods if kind == "minimum" else methods[:1]:
                start = time.process_time()
                turn = aspect_turn.ar_turn(t, ar, method=method)
                cpu = time.process_time() - start
                err = (turn.t_ms - truth_ms) / tf.FRAME_MS if turn.kind == kind else np.nan
                rows.append(
                    {
                        "family": family,
                        "true_kind": kind,
                        "method": method,
                        "noise_sd": noise,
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
                "cpu_ms": g["cpu_ms"].mean(),
            }
        )

    keys = ["family", "true_kind", "method"]
    by_noise = df.groupby([*keys, "noise_sd"]).apply(agg, include_groups=False).reset_index()
    overall = df.groupby(keys).apply(agg, include_groups=False).reset_index()
    overall["noise_sd"] = "all"
    return pd.concat([by_noise, overall], ignore_index=True)


def _charts(df: pd.DataFrame, summary: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(df["method"]))
    minima = df[df["true_kind"] == "minimum"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for method in methods:
        m = minima[minima["method"] == method]
        xs, ys = [], []
        for noise in NOISES:
            e = m[m["noise_sd"] == noise]["error_frames"].dropna().abs()
            xs.append(m[m["noise_sd"] == noise]["cpu_ms"].mean())
            ys.append(np.percentile(e, 95))
        ax.plot(xs, ys, "o-", label=method)
        for x, y, noise in zip(xs, ys, NOISES, strict=True):
            ax.annotate(f"{noise:g}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(1.0, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("CPU per curve (ms, shared machine)")
    ax.set_ylabel("p95 |turn error| over the minimum families (frames)")
    ax.set_title("AR turn: speed vs accuracy (labels: AR noise sd)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "turn_speed_accuracy.png", dpi=120, metadata={"Software": None})
    plt.close(fig)

    _family_chart(summary, methods)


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
    parser.add_argument(
        "--replot", action="store_true", help="redraw the family panels from the CSV only"
    )
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.replot:
        summary = pd.read_csv(OUT / "turn_families.csv")
        summary["noise_sd"] = summary["noise_sd"].astype(str)
        _family_chart(summary, list(dict.fromkeys(summary["method"])))
        return
    df = _run(args.curves, args.methods)
    summary = _summarise(df)
    summary.to_csv(OUT / "turn_families.csv", index=False, float_format="%.4g")
    _charts(df, summary)
    with pd.option_context("display.width", 200, "display.max_rows", 500):
        print(summary[summary["noise_sd"] == "all"].to_string(index=False))


if __name__ == "__main__":
    main()
