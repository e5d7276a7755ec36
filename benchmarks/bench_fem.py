"""Speed against accuracy of the mechanics hierarchy (closed form, fe_1d, fe_axisym).

Three scenes, each solved by every level and mesh size; the error is the largest
deviation of the total wall stress (elastic + viscous) over the history, divided by its
peak, against a reference:

- ``sphere_large_domain``: elastic sphere, R0 = 1 mm, load-stepped to stretch 4 in a
  large body (1D: B = 100 R0; 2D: 60 R0 x 60 R0 section). Reference: the exact closed
  form mu/2 (5 - 4/l - 1/l^4).
- ``e500_sample``: Table 4's E gel at 500 ul/min (R0 0.87 mm, R1 1.93 mm, tau 27.58 ms,
  240 fps over 5 tau), AR rising 1 -> 1.3, eta 7 Pa s, Table 2 E-gel Prony, in the
  16 x 10 mm cylinder. Reference: the finest fe_axisym mesh.
- ``ve500_sample``: VE gel at 500 ul/min (R0 1.08, R1 2.96 mm, tau 37.05 ms), spherical,
  VE Prony, same sample. Reference: the finest fe_axisym mesh.

CPU time is ``time.process_time`` of one ``wall_stress_history`` call with the level
forced. Writes ``results/benchmarks/fe_speed_accuracy.csv`` and ``.png``.

    python benchmarks/bench_fem.py            # all meshes (several minutes)
    python benchmarks/bench_fem.py --quick    # coarser set
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.mechanics import Material, cavity_pressure_infinite_pa, wall_stress_history

OUT = Path("results/benchmarks")
MU_PA = 2.0 * 2095.0  # Table 1 E-gel mean C10


def _growth(r0_mm, r1_mm, tau_ms, fps=240.0, n_tau=5.0):
    tau = tau_ms * 1e-3
    t = np.arange(0.0, n_tau * tau, 1.0 / fps)
    u = np.exp(-t / tau)
    return t, 1e-3 * (r0_mm + r1_mm * (1 - u)), 1e-3 * r1_mm / tau * u


def _scenes():
    t = np.linspace(0.0, 1.0, 9)
    a = 1e-3 * np.linspace(1.0, 4.0, 9)
    yield (
        "sphere_large_domain",
        dict(time_s=t, radius_m=a, velocity_m_s=np.full_like(a, 3e-3)),
        dict(outer_radius_m=1e-1, sample_radius_m=6e-2, sample_half_height_m=6e-2),
        Material(mu_pa=MU_PA),
        cavity_pressure_infinite_pa(a / a[0], MU_PA),
    )
    t, a, v = _growth(0.87, 1.93, 27.58)
    ar = 1.0 + 0.3 * (1 - np.exp(-t / 27.58e-3))
    yield (
        "e500_sample",
        dict(time_s=t, radius_m=a, aspect_ratio=ar, velocity_m_s=v),
        dict(outer_radius_m=5e-3),
        Material(mu_pa=MU_PA, eta_pa_s=7.0, prony_g=(0.14, 0.19), prony_tau_s=(588.0, 7986.0)),
        None,
    )
    t, a, v = _growth(1.08, 2.96, 37.05)
    yield (
        "ve500_sample",
        dict(time_s=t, radius_m=a, velocity_m_s=v),
        dict(outer_radius_m=5e-3),
        Material(
            mu_pa=2.0 * 1980.0, eta_pa_s=10.0, prony_g=(0.19, 0.21), prony_tau_s=(564.0, 5424.0)
        ),
        None,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer, coarser meshes")
    args = parser.parse_args()
    meshes_2d = [(6, 4), (8, 6), (12, 8), (16, 12), (24, 16)]
    meshes_1d = [6, 12, 24, 48]
    finest = (24, 16) if args.quick else (32, 24)
    if args.quick:
        meshes_2d = meshes_2d[:4]
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for scene, history, geometry, material, exact in _scenes():
        runs = [("closed_form", "", {})]
        runs += [("fe_1d", f"{n} el", {"n_elements_1d": n}) for n in meshes_1d]
        runs += [("fe_axisym", f"{m[0]}x{m[1]}", {"mesh_axisym": m}) for m in meshes_2d]
        if exact is None:
            runs.append(("fe_axisym", f"{finest[0]}x{finest[1]}", {"mesh_axisym": finest}))
        results = []
        for level, mesh, extra in runs:
            start = time.process_time()
            res = wall_stress_history(
                **history, **geometry, material=material, level=level, **extra
            )
            cpu = time.process_time() - start
            total = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
            results.append((level, mesh, res, cpu, total))
            print(f"{scene:20s} {level:12s} {mesh:7s} ok={res.ok} cpu {cpu:7.2f} s", flush=True)
        reference = exact if exact is not None else results[-1][4]
        ref_label = "closed form (exact)" if exact is not None else f"fe_axisym {finest}"
        peak = float(np.max(np.abs(reference)))
        for level, mesh, res, cpu, total in results:
            err = float(np.nanmax(np.abs(total - reference)) / peak) if res.ok else np.nan
            is_ref = exact is None and level == "fe_axisym" and mesh == f"{finest[0]}x{finest[1]}"
            rows.append(
                {
                    "scene": scene,
                    "level": level,
                    "mesh": mesh,
                    "n_steps_out": history["time_s"].size,
                    "ok": res.ok,
                    "cpu_s": cpu,
                    "error": 0.0 if is_ref else err,
                    "is_reference": is_ref,
                    "reference": ref_label,
                    "peak_wall_stress_pa": peak,
                    "max_stretch": res.max_stretch_reached,
                }
            )
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "fe_speed_accuracy.csv", index=False)
    print(table.to_string(index=False))
    _plot(table, OUT / "fe_speed_accuracy.png")


def _plot(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(table["scene"]))
    fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4.2), sharey=True)
    markers = {"closed_form": "s", "fe_1d": "o", "fe_axisym": "^"}
    for ax, scene in zip(np.atleast_1d(axes), scenes, strict=True):
        sub = table[(table["scene"] == scene) & ~table["is_reference"]]
        for level, grp in sub.groupby("level", sort=False):
            err = grp["error"].clip(lower=1e-7)
            ax.loglog(grp["cpu_s"].clip(lower=1e-4), err, markers[level] + "-", label=level)
            for _, r in grp.iterrows():
                if r["mesh"]:
                    ax.annotate(
                        r["mesh"], (max(r["cpu_s"], 1e-4), max(r["error"], 1e-7)), fontsize=7
                    )
        ax.axhline(0.005, color="grey", ls="--", lw=0.8)
        ax.axvline(20.0, color="grey", ls=":", lw=0.8)
        ax.set_title(f"{scene}\nreference: {sub['reference'].iloc[0]}", fontsize=9)
        ax.set_xlabel("CPU time per history (s)")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("max |wall stress error| / peak")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle("Mechanics levels: accuracy against CPU (dashed: 0.5 %, dotted: 20 s)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
