"""Pressure results of a baseline ``pressure.py`` against the installed one, log by log.

Run by hand (not by pytest), from the repository root::

    git show REV:src/cavrheo/pressure.py > /tmp/base_pressure.py
    python benchmarks/bench_pressure_same.py /tmp/base_pressure.py LOG_GLOB [LOG_GLOB ...]

Each log is analysed with the config's ``pressure:`` block by both modules; a log whose
reason, Pc, start or collapse differ is printed with both results and its dropped-line
counts. The last line says how many logs differ.
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import yaml
from bench_vision import load_baseline

import cavrheo.pressure as current

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline", help="a pressure.py to compare against")
    ap.add_argument("logs", nargs="+", help="glob patterns of Arduino logs")
    args = ap.parse_args()
    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["pressure"]
    base = load_baseline(args.baseline, "base_pressure")
    files = sorted({f for pattern in args.logs for f in glob.glob(pattern)})
    n_diff = 0
    for f in files:
        a = base.analyse_log(f, calibration=cfg)
        b = current.analyse_log(f, calibration=cfg)
        keys = ("reason", "pc_kpa", "t_start_s", "t_collapse_s")
        if any(getattr(a, k) != getattr(b, k) for k in keys):
            n_diff += 1
            print(f"{Path(f).name}\n  base: ok={a.ok} Pc={a.pc_kpa:.4f} {a.reason!r}")
            print(f"  new:  ok={b.ok} Pc={b.pc_kpa:.4f} {b.reason!r} dropped={b.dropped}")
    print(f"{len(files)} logs, {n_diff} differ")


if __name__ == "__main__":
    main()
