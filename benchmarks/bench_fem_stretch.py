"""Where fe_axisym breaks: the stretch it reaches against the history's stretch and AR path.

The 2D axisymmetric level prescribes the cavity wall as a spheroid whose material points
keep their parametric angle. When the aspect ratio changes while the cavity is many
times its stress-free size, the elements at the wall (radially squashed by ~1/stretch^2)
must also follow the change of shape, and at some stretch an element inverts (J <= 0):
``wall_stress_history`` then returns ``ok=False`` with the stretch reached, and the
workflow flags the sample. This benchmark maps that limit.

Histories: the growth law R(t) = R1 - (R1 - R0) exp(-t / tau) at 240 fps over 5 tau
(R1 0.9 mm, tau 28 ms), R0 = R1 / final stretch, for final stretches 3-16; AR paths
(linear in the history's fraction s = t / t_end unless said):

- ``sphere``: AR 1;
- ``const_1.9``: AR 1.9 throughout (the stress-free cavity already elongated);
- ``fall_1.9_1.15``: 1.9 -> 1.15;
- ``rise_1.1_2.0``: 1.1 -> 2.0 (an E gel's late rise);
- ``turn_1.9_1.15_1.5``: 1.9 -> 1.15 at s = 0.4 -> 1.5 (redteam4's gaps sample, where
  the workflow's fe_axisym stopped at stretch 6.35 of 11.7).

Each history is solved by ``fe_1d`` and by ``fe_axisym`` at the workflow's mesh (12 x 8)
and a radially refined one (24 x 8), level forced; the CSV has the stretch each reached,
the CPU, and the largest fe_1d vs fe_axisym difference of the total wall stress over the
part fe_axisym converged on (a fraction of its peak: the cost of the 1D model there).

``--walls`` compares the wall conditions of ``cylinder_axisym`` (bonded, sliding) in
one invocation; the CSV then has a ``wall`` column and the largest tangential over
normal nodal wall force of each run (``wall_tangential_ratio``: zero for the sliding
wall, the shear a prescribed tangential motion carries otherwise).

    python benchmarks/bench_fem_stretch.py            # writes results/benchmarks/fe_stretch.{csv,png}
    python benchmarks/bench_fem_stretch.py --quick    # stretches 3, 6, 12; one mesh
    python benchmarks/bench_fem_stretch.py --walls bonded,sliding --meshes 12x8 \
        --out fe_stretch_walls                        # the tenth session's comparison
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.mechanics import Material, wall_stress_history

OUT = Path("results/benchmarks")
R1_MM, TAU_MS, FPS = 0.9, 28.0, 240.0


def max_change_rel(total: np.ndarray, ref: np.ndarray) -> float:
    """Largest |total - ref| over the steps where both are finite, over the largest |ref|
    there (step 0, the stress-free reference state, left out); NaN with no such step."""
    both = np.isfinite(ref) & np.isfinite(total)
    both[0] = False
    if not both.any():
        return np.nan
    return float(np.max(np.abs(total[both] - ref[both])) / np.max(np.abs(ref[both])))


def history(stretch: float):
    tau = TAU_MS * 1e-3
    t = np.arange(0.0, 5 * tau, 1 / FPS)
    r1 = R1_MM * 1e-3
    r0 = r1 / stretch
    u = np.exp(-t / tau)
    return t, r1 - (r1 - r0) * u, (r1 - r0) / tau * u


def ar_path(name: str, t: np.ndarray) -> np.ndarray | None:
    s = t / t[-1]
    if name == "sphere":
        return None
    if name == "const_1.9":
        return np.full_like(t, 1.9)
    if name == "fall_1.9_1.15":
        return 1.9 + (1.15 - 1.9) * s
    if name == "rise_1.1_2.0":
        return 1.1 + (2.0 - 1.1) * s
    if name == "turn_1.9_1.15_1.5":
        return np.where(
            s < 0.4, 1.9 + (1.15 - 1.9) * s / 0.4, 1.15 + (1.5 - 1.15) * (s - 0.4) / 0.6
        )
    raise ValueError(name)


PATHS = ("sphere", "const_1.9", "fall_1.9_1.15", "rise_1.1_2.0", "turn_1.9_1.15_1.5")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="stretches 3, 6, 12; mesh 12x8 only")
    ap.add_argument("--walls", default="bonded", help="comma-separated wall conditions")
    ap.add_argument("--paths", default=",".join(PATHS), help="comma-separated AR paths")
    ap.add_argument("--stretches", default="", help="comma-separated final stretches")
    ap.add_argument("--meshes", default="", help="comma-separated meshes, e.g. 12x8,24x8")
    ap.add_argument("--out", default="fe_stretch", help="output stem under results/benchmarks")
    args = ap.parse_args()
    stretches = (3.0, 6.0, 12.0) if args.quick else (3.0, 4.5, 6.0, 8.0, 12.0, 16.0)
    meshes = ((12, 8),) if args.quick else ((12, 8), (24, 8))
    if args.stretches:
        stretches = tuple(float(x) for x in args.stretches.split(","))
    if args.meshes:
        meshes = tuple(tuple(int(n) for n in m.split("x")) for m in args.meshes.split(","))
    walls = args.walls.split(",")
    # Table 1's E gel (mu = 2 C10), Kelvin-Voigt eta 7 Pa s, no relaxation.
    material = Material(mu_pa=2 * 2095.0, eta_pa_s=7.0)
    rows = []
    for path in args.paths.split(","):
        for stretch in stretches:
            t, r, v = history(stretch)
            ar = ar_path(path, t)
            one = wall_stress_history(t, r, ar, material=material, level="fe_1d", velocity_m_s=v)
            total_1d = one.wall_stress_elastic_pa + one.wall_stress_viscous_pa
            for mesh, wall in ((m, w) for m in meshes for w in walls):
                start = time.process_time()
                res = wall_stress_history(
                    t, r, ar, material=material, level="fe_axisym", velocity_m_s=v,
                    mesh_axisym=mesh, wall_axisym=wall,
                )  # fmt: skip
                cpu = time.process_time() - start
                total = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
                diff = max_change_rel(total_1d, total)
                rows.append(
                    {
                        "ar_path": path,
                        "stretch_final": stretch,
                        "mesh": f"{mesh[0]}x{mesh[1]}",
                        "wall": wall,
                        "ok": res.ok,
                        "stretch_reached": res.max_stretch_reached,
                        "fraction_reached": res.max_stretch_reached / stretch,
                        "cpu_s": cpu,
                        "fe_1d_vs_axisym_rel": diff,
                        "peak_wall_stress_pa": float(np.nanmax(total)),
                        "wall_tangential_ratio": res.wall_tangential_ratio,
                        "reason": res.reason,
                    }
                )
                print(
                    f"{path:18s} stretch {stretch:5.1f} {rows[-1]['mesh']:5s} {wall:7s} "
                    f"ok={res.ok!s:5s} reached {res.max_stretch_reached:6.2f}  "
                    f"1d-vs-2d {diff:7.3%}  tang {res.wall_tangential_ratio:8.2e}  "
                    f"cpu {cpu:5.1f} s",
                    flush=True,
                )
    OUT.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows)
    table.to_csv(OUT / f"{args.out}.csv", index=False)
    plot(table, OUT / f"{args.out}.png")


def plot(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"bonded": "-", "sliding": "--"}
    for (name, mesh, wall), grp in table.groupby(["ar_path", "mesh", "wall"], sort=False):
        style = styles.get(wall, "-") if mesh == "12x8" else ":"
        axes[0].plot(
            grp["stretch_final"],
            grp["stretch_reached"],
            "o" + style,
            label=f"{name} {mesh} {wall}",
        )
        axes[1].plot(grp["stretch_final"], grp["fe_1d_vs_axisym_rel"] * 100, "o" + style)
    top = table["stretch_final"].max()
    axes[0].plot([0, top], [0, top], color="grey", lw=0.8, ls="--")
    axes[0].set_xlabel("final stretch R1/R0 of the history")
    axes[0].set_ylabel("stretch fe_axisym reached")
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("final stretch R1/R0 of the history")
    axes[1].set_ylabel("max |fe_1d - fe_axisym| / peak over the reached part (%)")
    axes[1].axhline(1.0, color="grey", lw=0.8, ls="--")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(
        "fe_axisym: where the element at the wall inverts (dashed left: the whole history)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
