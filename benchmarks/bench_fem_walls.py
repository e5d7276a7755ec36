"""fe_axisym's wall condition on demo-like and large-stretch histories: before -> after.

Each history is solved at the workflow's mesh (12 x 8) by three codes, interleaved in one
invocation so the CPU times compare (the machine is shared):

- ``base``: a copy of an earlier ``cavrheo/fe_cavity.py`` (``--base``, e.g. main's:
  ``git show main:src/cavrheo/fe_cavity.py > /tmp/fewall_base_fe_cavity.py``), whose wall
  nodes keep their parametric angle (bonded);
- ``bonded``: this tree, ``wall="bonded"`` (same wall, new Newton start);
- ``sliding``: this tree, ``wall="sliding"`` (the default: no tangential wall traction).

Histories: the growth law R(t) = R0 + R1 (1 - exp(-t / tau)) of Table 4 at 240 fps over
5 tau (``demo_*``: stretch 2-5.7, AR 1.2-1.5 as the demo's samples) and R(t) = R1 - (R1 -
R0) exp(-t / tau) for the large-stretch ones (``turn_*``: AR 1.9 -> 1.15 at 40 % of the
history -> 1.5, the AR minimum at stretch ~10-14; ``redteam4_gaps``: R0 76 um -> R1 886
um, stretch 11.7, redteam4's ``gaps`` sample where the workflow flagged fe_axisym).

Columns: code, ok, stretch reached, CPU (``time.process_time``), peak total wall stress,
its change against ``base`` (over the part both reached, as a fraction of the base
peak), the largest tangential / normal nodal wall force, the smallest J, and the
reason. Writes ``results/benchmarks/fe_walls.{csv,png}``.

    python benchmarks/bench_fem_walls.py --base /tmp/fewall_base_fe_cavity.py
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from bench_fem_stretch import max_change_rel
from bench_vision import load_baseline

from cavrheo import fe_cavity
from cavrheo.mechanics import Material

OUT = Path("results/benchmarks")
FPS = 240.0
E_GEL = Material(mu_pa=2 * 2095.0, eta_pa_s=7.0, prony_g=(0.14, 0.19), prony_tau_s=(588.0, 7986.0))
VE_GEL = Material(
    mu_pa=2 * 1980.0, eta_pa_s=10.0, prony_g=(0.19, 0.21), prony_tau_s=(564.0, 5424.0)
)


def _growth_table4(r0_mm, r1_mm, tau_ms):
    tau = tau_ms * 1e-3
    t = np.arange(0.0, 5 * tau, 1 / FPS)
    u = np.exp(-t / tau)
    return t, 1e-3 * (r0_mm + r1_mm * (1 - u)), 1e-3 * r1_mm / tau * u


def _growth_to(r0_mm, r1_mm, tau_ms):
    tau = tau_ms * 1e-3
    t = np.arange(0.0, 5 * tau, 1 / FPS)
    u = np.exp(-t / tau)
    r0, r1 = 1e-3 * r0_mm, 1e-3 * r1_mm
    return t, r1 - (r1 - r0) * u, (r1 - r0) / tau * u


def _turn(t, lo=1.15, start=1.9, end=1.5, at=0.4):
    s = t / t[-1]
    return np.where(s < at, start + (lo - start) * s / at, lo + (end - lo) * (s - at) / (1 - at))


def histories():
    """(name, t, a, v, ar, material)."""
    t, a, v = _growth_table4(0.87, 1.93, 27.58)
    yield "demo_E500_rise_1.0_1.3", t, a, v, 1.0 + 0.3 * (1 - np.exp(-t / 27.58e-3)), E_GEL
    t, a, v = _growth_table4(0.46, 2.16, 15.2)
    yield "demo_E8000_rise_1.0_1.3", t, a, v, 1.0 + 0.3 * t / t[-1], E_GEL
    t, a, v = _growth_table4(0.87, 1.93, 27.58)
    yield "demo_E500_fall_1.5_1.2", t, a, v, 1.5 - 0.3 * t / t[-1], E_GEL
    t, a, v = _growth_table4(1.08, 2.96, 37.05)
    yield "demo_VE500_turn_1.4_1.2_1.35", t, a, v, _turn(t, 1.2, 1.4, 1.35), VE_GEL
    t, a, v = _growth_table4(1.08, 2.96, 37.05)
    yield "demo_VE500_sphere", t, a, v, np.ones_like(t), VE_GEL
    t, a, v = _growth_to(0.076, 0.886, 28.0)
    yield "redteam4_gaps_turn_1.89_1.15_1.5", t, a, v, _turn(t, 1.15, 1.89, 1.5), E_GEL
    t, a, v = _growth_to(0.9 / 16, 0.9, 28.0)
    yield "turn_1.9_1.15_1.5_stretch16", t, a, v, _turn(t), E_GEL


def _solve(module, wall, t, a, v, ar, material, mesh):
    kw = {} if wall is None else {"wall": wall}
    disc = module.cylinder_axisym(
        a[0], 8e-3, 5e-3, n_radial=mesh[0], n_theta=mesh[1], reference_ar=float(ar[0]), **kw
    )
    start = time.process_time()
    res = module.solve_history(disc, material.law(), t, a, ar, v)
    return res, time.process_time() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="copy of the earlier fe_cavity.py")
    ap.add_argument("--mesh", default="12x8", help="radial x angular elements")
    ap.add_argument("--only", default="", help="comma-separated history names")
    args = ap.parse_args()
    base = load_baseline(args.base, "fe_cavity_base")
    mesh = tuple(int(n) for n in args.mesh.split("x"))
    codes = (
        ("base", base, None),
        ("bonded", fe_cavity, "bonded"),
        ("sliding", fe_cavity, "sliding"),
    )
    rows = []
    for name, t, a, v, ar, material in histories():
        if args.only and name not in args.only.split(","):
            continue
        totals = {}
        for code, module, wall in codes:
            res, cpu = _solve(module, wall, t, a, v, ar, material, mesh)
            total = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
            totals[code] = total
            ref = totals["base"]
            change = max_change_rel(total, ref)
            rows.append(
                {
                    "history": name,
                    "code": code,
                    "mesh": args.mesh,
                    "stretch_final": a[-1] / a[0],
                    "ok": res.ok,
                    "stretch_reached": res.max_stretch_reached,
                    "cpu_s": cpu,
                    "peak_wall_stress_pa": float(np.nanmax(total)),
                    "change_vs_base_rel": change,
                    # Only where base reached the end (else the peaks span different parts).
                    "peak_change_vs_base_rel": float(np.nanmax(total) / np.nanmax(ref) - 1)
                    if np.isfinite(ref[-1])
                    else np.nan,
                    "wall_tangential_ratio": getattr(res, "wall_tangential_ratio", np.nan),
                    "min_jacobian": getattr(res, "min_jacobian", np.nan),
                    "newton_iterations": res.newton_iterations,
                    "reason": res.reason,
                }
            )
            r = rows[-1]
            print(
                f"{name:34s} {code:7s} ok={res.ok!s:5s} reached {r['stretch_reached']:6.2f}/"
                f"{r['stretch_final']:5.2f} cpu {cpu:5.1f} s peak {r['peak_wall_stress_pa']:8.1f} Pa "
                f"change {change:8.2e} tang {r['wall_tangential_ratio']:8.2e}",
                flush=True,
            )
    OUT.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "fe_walls.csv", index=False)
    plot(table, OUT / "fe_walls.png")


def plot(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(table["history"]))
    x = np.arange(len(names))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for k, code in enumerate(("base", "bonded", "sliding")):
        sub = table[table["code"] == code].set_index("history").loc[names]
        off = (k - 1) * 0.27
        axes[0].bar(x + off, sub["stretch_reached"] / sub["stretch_final"], 0.27, label=code)
        axes[1].bar(x + off, sub["cpu_s"], 0.27, label=code)
        axes[2].bar(x + off, 100 * sub["peak_change_vs_base_rel"], 0.27, label=code)
    axes[0].set_ylabel("fraction of the history reached")
    axes[1].set_ylabel("CPU s per history (shared machine)")
    axes[2].set_ylabel("peak wall stress change vs base (%)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=35, ha="right", fontsize=7)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.suptitle("fe_axisym wall: base (bonded, main) / bonded (new Newton start) / sliding")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
