"""Benchmark: how long `snakemake -n` takes to plan a run of N samples.

Run by hand (not by pytest), from the repository root:

    python benchmarks/bench_dryrun.py [--sizes 10 100 1000] [--repeats 2]
        [--out results/benchmarks] [--profile] [--floor 8 4] [--no-workflow-profile]
        [--tree LABEL=DIR ...] [--variant LABEL=ARGS ...] [--calls] [--plot CSV]

For each size, a lab folder with N rows (placeholder movie and log files: a dry run
checks that they exist, never reads them) is planned with a dry run in a fresh working
directory: what a user types, ``snakemake -n --cores 2 --config data_dir=FOLDER``, with
the workflow's default profile (``profiles/default``, applied to every run);
``--no-workflow-profile`` adds ``--workflow-profile none`` (how earlier sessions
measured). Wall time and the CPU time of the snakemake process (user + system, from
``resource.getrusage`` of the child) are reported: on a loaded machine wall time counts
other people's work too. ``--profile`` also writes a cProfile dump of the largest size
(``dryrun_profile.prof``) and prints its top entries.

``--floor K`` also plans a bare Snakefile with K shell rules per sample (Snakemake's own
per-job cost, the floor under any workflow with K jobs a sample).

``--tree LABEL=DIR`` also plans the workflow of another checkout (say ``git worktree add
/tmp/before HEAD~1``) and ``--variant LABEL=ARGS`` this workflow with extra command-line
arguments (say ``quiet="--quiet rules"``): levers are compared in one invocation, the
repeats interleaved (workflow, trees, variants, floors, then the next repeat), so that a
change of machine load falls on all of them alike. The CSV's ``ratio_to_floor`` is each
run's CPU time over the median CPU time of the smallest bare floor at its size.

``--calls`` also plans each workflow and floor once more under cProfile and writes the
total number of Python function calls (``dryrun_calls.csv``): a count of the work done
that the machine's load does not change (CPU time varied by +-20 % between identical
runs on the shared 2-core machine), for levers worth a few per cent.

``--plot CSV`` only redraws ``dryrun.png`` from a ``dryrun.csv`` written before.

Writes ``dryrun.csv`` (samples, repeat, wall_s, cpu_s, jobs, workflow,
slurm_plugin_import_s) and ``dryrun.png``.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def lab_folder(root: Path, n: int) -> Path:
    """N samples with empty placeholder movie and log files."""
    (root / "movies").mkdir(parents=True)
    (root / "logs").mkdir()
    lines = ["sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"]
    for i in range(n):
        (root / "movies" / f"m{i}.mp4").touch()
        (root / "logs" / f"p{i}.txt").touch()
        gel = "E" if i % 2 else "VE"
        rate = 500 * (1 + i % 6)
        lines.append(f"s{i}\t{gel}\t{i % 3}\t{rate}\tmovies/m{i}.mp4\tlogs/p{i}.txt\t240\t36")
    (root / "samples.tsv").write_text("\n".join(lines) + "\n")
    return root


def command(
    work: Path,
    data: Path,
    *,
    profile: Path | None = None,
    workflow_profile: bool = True,
    root: Path = ROOT,
    extra: tuple[str, ...] = (),
) -> list[str]:
    runner = [sys.executable]
    if profile is not None:
        runner += ["-m", "cProfile", "-o", str(profile)]
    return [
        *runner,
        "-m",
        "snakemake",
        "--snakefile",
        str(root / "Snakefile"),
        "--configfile",
        str(root / "config" / "config.yaml"),
        "--directory",
        str(work),
        *([] if workflow_profile else ["--workflow-profile", "none"]),
        "-n",
        "--cores",
        "2",
        "--config",
        f"data_dir={data}",
        *extra,
    ]


def dry_run(work: Path, data: Path, **options) -> tuple[float, float, int]:
    """(wall s, CPU s, jobs planned) of one dry run (``options``: those of ``command``)."""
    return _timed_plan(command(work, data, **options))


def _timed_plan(cmd: list[str]) -> tuple[float, float, int]:
    """(wall s, CPU s of the child, jobs in the plan's "total" line) of one ``snakemake -n``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    match = re.search(r"^total\s+(\d+)", result.stdout, flags=re.MULTILINE)
    return wall, cpu, int(match.group(1)) if match else -1


FLOOR_SNAKEFILE = """
IDS = [f"s{i}" for i in range(int(config["n_samples"]))]
STAGES = [f"r{k}" for k in range(int(config["n_rules"]))]

rule all:
    input:
        [f"results/{STAGES[-1]}/{s}.txt" for s in IDS],

for k, stage in enumerate(STAGES):
    rule:
        name: stage
        input:
            (lambda w, p=STAGES[k - 1]: f"results/{p}/{w.sample}.txt") if k else []
        output:
            f"results/{stage}/{{sample}}.txt"
        shell:
            "touch {output}"
"""


def floor_command(root: Path, n: int, rules: int, profile: Path | None = None) -> list[str]:
    """``snakemake -n`` of Snakemake alone: ``rules`` bare shell rules per sample (one
    input, one output, no params, log, benchmark or conda), the same snakemake."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "Snakefile").write_text(FLOOR_SNAKEFILE)
    runner = [sys.executable] + (["-m", "cProfile", "-o", str(profile)] if profile else [])
    return [*runner, "-m", "snakemake", "--snakefile", str(root / "Snakefile"),
            "--directory", str(root), "--workflow-profile", "none", "-n", "--cores", "2",
            "--config", f"n_samples={n}", f"n_rules={rules}"]  # fmt: skip


def floor_dry_run(root: Path, n: int, rules: int) -> tuple[float, float, int]:
    """(wall, CPU, jobs) of the bare floor (:func:`floor_command`)."""
    return _timed_plan(floor_command(root, n, rules))


def profiled_calls(cmd: list[str], dump: Path) -> int:
    """Python function calls (primitive and recursive) of one profiled dry run."""
    import pstats

    _timed_plan(cmd)
    return pstats.Stats(str(dump)).total_calls


def plugin_startup_s() -> float:
    """Wall time of importing the SLURM executor plugin in a fresh process (0 if absent).

    Every ``snakemake`` start imports the installed executor plugins; the SLURM plugin
    (the ``[slurm]`` extra) then runs ``scontrol show config`` with a 10 s timeout. On a
    machine with SLURM's client but no reachable controller that waits ~9 s: a cost of
    the machine, not of the workflow (none where SLURM is absent or its controller
    answers), reported apart so that the two are not confused.
    """
    code = "import importlib.util as u, sys; sys.exit(u.find_spec('snakemake_executor_plugin_slurm') is None)"
    if subprocess.run([sys.executable, "-c", code]).returncode:
        return 0.0
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import snakemake_executor_plugin_slurm"], check=True)
    return time.perf_counter() - start


def plot(table: pd.DataFrame, path: Path) -> None:
    """Time against sheet length (several sizes), or, for one size, each workflow's CPU
    and wall time as bars (median, whiskers min-max) with the CPU ratio to the floor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    load = f"1-min load {table['load_1min'].min():.1f}-{table['load_1min'].max():.1f}"
    fig, ax = plt.subplots(figsize=(6, 3.8))
    if table["samples"].nunique() > 1:
        for name, cell in table.groupby("workflow", sort=False):
            summary = cell.groupby("samples")[["wall_s", "cpu_s"]].min()
            ax.plot(summary.index, summary["wall_s"], "o-", label=f"{name}: wall (best)")
            ax.plot(summary.index, summary["cpu_s"], "s--", label=f"{name}: CPU (best)")
        ax.set_xscale("log")
        ax.set_xlabel("samples in samples.tsv")
    else:
        names = list(dict.fromkeys(table["workflow"]))
        for offset, column, label in ((-0.2, "cpu_s", "CPU"), (0.2, "wall_s", "wall")):
            cells = [table.loc[table["workflow"] == name, column] for name in names]
            median = [cell.median() for cell in cells]
            spread = [[m - c.min() for m, c in zip(median, cells, strict=True)],
                      [c.max() - m for m, c in zip(median, cells, strict=True)]]  # fmt: skip
            x = [i + offset for i in range(len(names))]
            ax.bar(x, median, width=0.4, yerr=spread, capsize=3, label=f"{label} (median, min-max)")
        if "ratio_to_floor" in table:
            for i, name in enumerate(names):
                ratio = table.loc[table["workflow"] == name, "ratio_to_floor"].median()
                cpu = table.loc[table["workflow"] == name, "cpu_s"].median()
                ax.annotate(f"{ratio:.2f}x", (i - 0.2, cpu), ha="center", va="bottom", fontsize=7)
        ax.set_xticks(range(len(names)), [n.replace(", ", "\n") for n in names], fontsize=7)
        ax.set_xlabel(f"{table['samples'].iloc[0]} samples (CPU ratio to the smallest bare floor)")
    ax.axhline(10, color="tab:red", lw=0.8, ls=":", label="goal: 10 s at 1000 samples")
    ax.set_ylabel("snakemake -n (s)")
    ax.set_title(f"dry-run time, {load}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    parser.add_argument("--profile", action="store_true")
    parser.add_argument(
        "--floor",
        type=int,
        nargs="*",
        default=[],
        metavar="RULES",
        help="also time bare Snakefiles with this many rules per sample (Snakemake's floor)",
    )
    parser.add_argument(
        "--no-workflow-profile",
        action="store_true",
        help="plan with --workflow-profile none (not what a user types)",
    )
    parser.add_argument(
        "--tree",
        nargs="*",
        default=[],
        metavar="LABEL=DIR",
        help="also plan the workflow of another checkout (same lab folder, same repeats)",
    )
    parser.add_argument(
        "--variant",
        nargs="*",
        default=[],
        metavar="LABEL=ARGS",
        help="also plan this workflow with extra snakemake arguments (split on spaces)",
    )
    parser.add_argument(
        "--calls",
        action="store_true",
        help="also count each plan's Python function calls once under cProfile",
    )
    parser.add_argument(
        "--plot",
        type=Path,
        metavar="CSV",
        help="only redraw dryrun.png (in --out) from a dryrun.csv written before",
    )
    args = parser.parse_args()
    if args.plot:
        plot(pd.read_csv(args.plot), args.out / "dryrun.png")
        return
    use_profile = not args.no_workflow_profile
    args.out.mkdir(parents=True, exist_ok=True)
    name = "cavrheo" if use_profile else "cavrheo, no profile"
    plans = [(name, {"root": ROOT})]
    for spec in args.tree:
        label, _, folder = spec.partition("=")
        plans.append((label, {"root": Path(folder).resolve()}))
    for spec in args.variant:
        label, _, extra = spec.partition("=")
        plans.append((label, {"root": ROOT, "extra": tuple(extra.split())}))
    rows = []

    def record(n, repeat, label, timing):
        wall, cpu, jobs = timing
        rows.append({"samples": n, "repeat": repeat, "wall_s": wall, "cpu_s": cpu, "jobs": jobs,
                     "workflow": label, "load_1min": os.getloadavg()[0]})  # fmt: skip
        print(f"{n:5d} samples, {label}: {jobs} jobs, wall {wall:.2f} s, cpu {cpu:.2f} s, "
              f"load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            data = lab_folder(Path(tmp) / f"lab{n}", n)
            for repeat in range(args.repeats):
                for i, (label, options) in enumerate(plans):
                    work = Path(tmp) / f"work{n}_{repeat}_{i}"
                    work.mkdir()
                    timing = dry_run(work, data, workflow_profile=use_profile, **options)
                    record(n, repeat, label, timing)
                for k in args.floor:
                    root = Path(tmp) / f"floor{k}_{n}_{repeat}"
                    record(n, repeat, f"bare, {k} rules/sample", floor_dry_run(root, n, k))
        if args.calls:
            n, counts = max(args.sizes), []
            data, dump = Path(tmp) / f"lab{n}", Path(tmp) / "calls.prof"
            for i, (label, options) in enumerate(plans):
                work = Path(tmp) / f"calls{i}"
                work.mkdir()
                cmd = command(work, data, profile=dump, workflow_profile=use_profile, **options)
                counts.append({"workflow": label, "samples": n, "calls": profiled_calls(cmd, dump)})
                print(f"{label}: {counts[-1]['calls']} calls", flush=True)
            for k in args.floor:
                cmd = floor_command(Path(tmp) / f"calls_floor{k}", n, k, profile=dump)
                counts.append({"workflow": f"bare, {k} rules/sample", "samples": n,
                               "calls": profiled_calls(cmd, dump)})  # fmt: skip
                print(f"bare {k}: {counts[-1]['calls']} calls", flush=True)
            calls = pd.DataFrame(counts)
            if args.floor:
                smallest = calls["workflow"] == f"bare, {min(args.floor)} rules/sample"
                calls["ratio_to_floor"] = calls["calls"] / calls.loc[smallest, "calls"].iloc[0]
            calls.to_csv(args.out / "dryrun_calls.csv", index=False)
            print(calls.to_string(index=False))
        if args.profile:
            n = max(args.sizes)
            work = Path(tmp) / "work_profile"
            work.mkdir()
            dump = args.out / "dryrun_profile.prof"
            dry_run(work, Path(tmp) / f"lab{n}", profile=dump, workflow_profile=use_profile)
            import pstats

            pstats.Stats(str(dump)).sort_stats("cumulative").print_stats(25)
    table = pd.DataFrame(rows)
    if args.floor:
        floor = table[table["workflow"] == f"bare, {min(args.floor)} rules/sample"]
        yardstick = floor.groupby("samples")["cpu_s"].median()
        table["ratio_to_floor"] = table["cpu_s"] / table["samples"].map(yardstick)
    table["slurm_plugin_import_s"] = plugin_startup_s()
    print(
        f"of the wall time, SLURM plugin start-up: {table['slurm_plugin_import_s'].iloc[0]:.1f} s"
    )
    table.to_csv(args.out / "dryrun.csv", index=False)
    plot(table, args.out / "dryrun.png")
    columns = [c for c in ("wall_s", "cpu_s", "ratio_to_floor") if c in table]
    with pd.option_context("display.width", 200, "display.max_columns", None):
        print(table.groupby(["workflow", "samples"], sort=False)[columns].agg(["min", "median"]))


if __name__ == "__main__":
    main()
