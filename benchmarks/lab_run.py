"""Run the workflow on a lab folder through the CLI, as a user would (the red-team
benchmarks' end-to-end check; each generator stays its own, only this harness is shared)."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def run_lab_folder(data: Path, run: Path, stderr_tail: int = 3000) -> pd.DataFrame:
    """``snakemake --config data_dir=data`` in ``run`` (2 cores, no workflow profile);
    prints the command, exit code and wall time (and the stderr's tail on failure);
    returns ``run/results/samples.csv``."""
    run.mkdir(exist_ok=True)
    cmd = ["snakemake", "--snakefile", str(ROOT / "Snakefile"), "--configfile",
           str(ROOT / "config" / "config.yaml"), "--directory", str(run), "--cores", "2",
           "--workflow-profile", "none", "--config", f"data_dir={data}"]  # fmt: skip
    print(" ".join(cmd), flush=True)
    t0 = time.time()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    print(f"snakemake exit {res.returncode} in {time.time() - t0:.0f} s", flush=True)
    if res.returncode != 0:
        print(res.stderr[-stderr_tail:])
    return pd.read_csv(run / "results" / "samples.csv")
