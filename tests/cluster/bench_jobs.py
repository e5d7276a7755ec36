"""Cluster jobs per sample, with and without the profile's grouping, on a real SLURM.

Runs the demo samples through ``--workflow-profile workflow/profiles/slurm`` (or a copy
of it without ``groups``/``group-components``) in a fresh folder, counts the ``sbatch``
submissions Snakemake reports, and appends one row per run to
``results/benchmarks/cluster_jobs.csv``: variant, samples, jobs, jobs per sample (the
jobs that carry a sample's rules, group jobs counted once), wall time, exit code.

    sudo tests/cluster/start_slurm.sh
    python tests/cluster/bench_jobs.py --grouping on off
    python tests/cluster/bench_jobs.py --grouping on --status-command sacct --timeout 300

``--status-command`` passes ``--slurm-status-command`` (to measure the plugin's sacct and
squeue modes on a cluster with or without accounting).
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "workflow" / "profiles" / "slurm"
OUT = ROOT / "results" / "benchmarks" / "cluster_jobs.csv"
SUBMITTED = re.compile(r"has been submitted with SLURM jobid (\d+) \(log: (\S+)\)")


def _profile_copy(folder: Path, grouping: bool) -> Path:
    config = yaml.safe_load((PROFILE / "config.yaml").read_text())
    if not grouping:
        config.pop("groups", None)
        config.pop("group-components", None)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return folder


def _jobs_per_sample(log: str, logdir: Path, samples: list[str]) -> dict[str, int]:
    """Submitted jobs that ran at least one rule of each sample, read from each job's
    SLURM log (kept with --slurm-keep-successful-logs): the Snakemake inside the job
    prints the wildcards of every rule it runs."""
    counts = dict.fromkeys(samples, 0)
    for jobid in (m.group(1) for m in SUBMITTED.finditer(log)):
        files = list(logdir.rglob(f"{jobid}.log"))
        text = files[0].read_text(errors="replace") if files else ""
        for sample in set(re.findall(r"wildcards: sample=([\w.-]+)", text)) & set(samples):
            counts[sample] += 1
    return counts


def run(samples: list[str], grouping: bool, status: str | None, timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="cavrheo-bench-jobs-") as tmp:
        profile = _profile_copy(Path(tmp) / "profile", grouping)
        workdir = Path(tmp) / "work"
        logdir = Path(tmp) / "slurm_logs"
        command = [
            sys.executable, "-m", "snakemake",
            "--snakefile", str(ROOT / "Snakefile"),
            "--configfile", str(ROOT / "config" / "config.yaml"),
            "--directory", str(workdir),
            "--workflow-profile", str(profile),
            "--slurm-init-seconds-before-status-checks", "5",
            "--slurm-keep-successful-logs", "--slurm-logdir", str(logdir),
            *(["--slurm-status-command", status] if status else []),
            "--config", "only_samples=[" + ",".join(samples) + "]",
        ]  # fmt: skip
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        started = time.perf_counter()
        try:
            result = subprocess.run(
                command, capture_output=True, text=True, timeout=timeout, env=env,
                stdin=subprocess.DEVNULL,
            )  # fmt: skip
            code, log = result.returncode, result.stdout + result.stderr
        except subprocess.TimeoutExpired as err:
            code = "timeout"
            log = (err.stdout or b"").decode() + (err.stderr or b"").decode()
            ids = [m.group(1) for m in SUBMITTED.finditer(log)]
            if ids:  # leave no job of the killed run behind
                subprocess.run(["scancel", *ids], check=False)
        elapsed = time.perf_counter() - started
        (Path(tmp) / "snakemake.log").write_text(log)
        per_sample = _jobs_per_sample(log, logdir, samples)
        jobs = len(SUBMITTED.findall(log))
        return {
            "grouping": "on" if grouping else "off",
            "status_command": status or "plugin default",
            "samples": len(samples),
            "jobs": jobs,
            "jobs_per_sample": ";".join(f"{s}={n}" for s, n in per_sample.items()),
            "across_sample_jobs": jobs - sum(per_sample.values()),
            "wall_s": round(elapsed, 1),
            "exit": code,
            "last_lines": " | ".join(log.strip().splitlines()[-3:])[-300:],
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", nargs="+", default=["E_0500_b1", "E_4000_b2", "VE_8000_b3"])
    parser.add_argument("--grouping", nargs="+", choices=["on", "off"], default=["on", "off"])
    parser.add_argument("--status-command", choices=["sacct", "squeue"], default=None)
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per run")
    args = parser.parse_args()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    new = not OUT.exists()
    with OUT.open("a", newline="") as handle:
        for variant in args.grouping:
            row = run(args.samples, variant == "on", args.status_command, args.timeout)
            print(row, flush=True)
            writer = csv.DictWriter(handle, fieldnames=list(row))
            if new:
                writer.writeheader()
                new = False
            writer.writerow(row)
            handle.flush()


if __name__ == "__main__":
    main()
