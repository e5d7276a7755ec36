"""The workflow on a real SLURM: the cluster profile, its resources, its group jobs.

Needs a running SLURM (``sudo tests/cluster/start_slurm.sh``; CI starts one) and the
``slurm`` extra. Without them every test here is skipped with the reason; with
``CAVRHEO_REQUIRE_SLURM=1`` (set by .ci/run) a missing cluster fails instead, so CI
cannot pass by skipping.

One module-scoped run of three demo samples through ``--workflow-profile
workflow/profiles/slurm`` is compared with a local ``--cores 2`` run of the same samples;
SLURM's own records (``sacct`` with accounting, otherwise the ``jobcomp/filetxt`` log
that start_slurm.sh configures) prove that every job went through the scheduler with the
profile's per-rule resources, and that one sample's small rules ran as one job.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import DEMO_ONLY, DEMO_SAMPLES, ROOT, snakemake_command

from cavrheo.contract import FRAME_COLUMNS, MECHANICS_COLUMNS, SAMPLE_COLUMNS

pytestmark = pytest.mark.slurm

PROFILE = ROOT / "workflow" / "profiles" / "slurm"
SAMPLES, ONLY = DEMO_SAMPLES, DEMO_ONLY  # conftest's demo_run: the local reference
TOLERANCE = 1e-9
# Columns that measure the run, not the result.
TIMING_COLUMNS = {"cpu_s"}
# Per-sample rules the profile leaves as jobs of their own (none: all are grouped).
UNGROUPED_PER_SAMPLE: set[str] = set()
SUBMITTED = re.compile(r"has been submitted with SLURM jobid (\d+) \(log: (\S+)\)")


def _cluster_problem() -> str | None:
    """Why no SLURM test can run here, or None when a cluster answers."""
    if shutil.which("sbatch") is None:
        return "no SLURM here: sbatch not found (start one: sudo tests/cluster/start_slurm.sh)"
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return 'snakemake-executor-plugin-slurm missing: pip install -e ".[slurm]"'
    try:
        ping = subprocess.run(
            ["sinfo", "-h", "-o", "%t"], capture_output=True, text=True, timeout=20
        )
    except subprocess.TimeoutExpired:
        return "sbatch found but no SLURM controller answered sinfo within 20 s"
    states = ping.stdout.split()
    if ping.returncode != 0 or not states:
        return f"sbatch found but no SLURM controller answers: {ping.stderr.strip()[:200]}"
    if not any(state.rstrip("*~#") in {"idle", "mix", "alloc"} for state in states):
        return f"SLURM answers but no node is usable (states: {' '.join(states)})"
    return None


@pytest.fixture(scope="module")
def cluster() -> dict[str, str]:
    problem = _cluster_problem()
    if problem:
        if os.environ.get("CAVRHEO_REQUIRE_SLURM") == "1":
            pytest.fail(f"CAVRHEO_REQUIRE_SLURM=1 but {problem}")
        pytest.skip(problem)
    show = subprocess.run(
        ["scontrol", "show", "config"], capture_output=True, text=True, check=True, timeout=30
    ).stdout
    config = dict(re.findall(r"^(\w+)\s*=\s*(.*?)\s*$", show, flags=re.MULTILINE))
    partitions = subprocess.run(
        ["sinfo", "-h", "-o", "%P"], capture_output=True, text=True, check=True, timeout=30
    ).stdout.split()
    default = next((p.rstrip("*") for p in partitions if p.endswith("*")), "")
    return {
        "accounting": config.get("AccountingStorageType", ""),
        "jobcomp": config.get("JobCompType", ""),
        "jobcomp_loc": config.get("JobCompLoc", ""),
        "partition": default,
    }


def _slurm_command(workdir: Path, cluster: dict[str, str], *args: str) -> list[str]:
    extra = ["--slurm-init-seconds-before-status-checks", "5"]  # quick polls for a test
    if cluster["accounting"].endswith("/none"):
        # No database: sacct has no data, so the plugin must ask squeue (MinJobAge=300).
        extra += ["--slurm-status-command", "squeue"]
    return snakemake_command(
        workdir, "--workflow-profile", str(PROFILE), *extra, *args, "--config", ONLY,
        profile=True,
    )  # fmt: skip


def _run(command: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=2400, env=env, stdin=subprocess.DEVNULL
    )
    assert result.returncode == 0, (
        f"{' '.join(command)} failed ({result.returncode}):\n"
        f"{result.stdout[-6000:]}\n{result.stderr[-10000:]}"
    )
    return result


@dataclass
class ClusterRun:
    workdir: Path
    local: Path
    cluster: dict[str, str]
    jobs: dict[str, str]  # SLURM job id -> the plugin's log path (names rule or group)
    log: str


@pytest.fixture(scope="module")
def slurm_run(cluster, tmp_path_factory, request) -> ClusterRun:
    # The local run is the session's demo_run (conftest: the same samples, --cores 2),
    # asked for only once the cluster is known to be there (a session fixture named in
    # the signature would run before the module-scoped ``cluster`` could skip).
    local = request.getfixturevalue("demo_run")
    workdir = tmp_path_factory.mktemp("slurm_run")
    result = _run(_slurm_command(workdir, cluster))
    log = result.stdout + result.stderr
    jobs = dict(SUBMITTED.findall(log))
    assert jobs, f"no job was submitted to SLURM:\n{log[-4000:]}"
    return ClusterRun(workdir, local, cluster, jobs, log)


def _profile() -> dict:
    return yaml.safe_load((PROFILE / "config.yaml").read_text())


def _rule_limits(rule: str) -> tuple[int, int, int]:
    """(runtime min, mem MB, CPUs) the profile gives one rule."""
    profile = _profile()
    resources = {**profile["default-resources"], **profile["set-resources"].get(rule, {})}
    return (
        int(resources["runtime"]),
        int(resources["mem_mb"]),
        int(profile.get("set-threads", {}).get(rule, 1)),
    )


def _minutes(limit: str) -> int:
    """SLURM time limit ([D-]HH:MM:SS or MM:SS) in minutes."""
    days, _, clock = limit.rpartition("-")
    parts = [int(p) for p in clock.split(":")]
    while len(parts) < 3:
        parts.insert(0, 0)
    hours, minutes, seconds = parts
    return (int(days or 0) * 24 + hours) * 60 + minutes + (seconds > 0)


def _megabytes(mem: str) -> int:
    match = re.fullmatch(r"([\d.]+)([KMGT]?)n?c?", mem)
    assert match, mem
    scale = {"K": 1 / 1024, "": 1, "M": 1, "G": 1024, "T": 1024 * 1024}[match.group(2)]
    return round(float(match.group(1)) * scale)


def _records(run: ClusterRun) -> pd.DataFrame:
    """One row per submitted job, from SLURM's own records: state, partition, limits."""
    ids = sorted(run.jobs, key=int)
    if not run.cluster["accounting"].endswith("/none"):
        out = subprocess.run(
            ["sacct", "-P", "-n", "-j", ",".join(ids),
             "--format=JobID,State,Partition,ReqCPUS,ReqMem,Timelimit,NodeList"],
            capture_output=True, text=True, check=True, timeout=60,
        ).stdout  # fmt: skip
        rows = [line.split("|") for line in out.splitlines() if line]
        table = pd.DataFrame(
            rows, columns=["job", "state", "partition", "cpus", "mem", "limit", "nodes"]
        )
        steps = table[table["job"].str.contains(r"\.\d+$")].copy()
        steps["parent"] = steps["job"].str.split(".").str[0]
        table = table[table["job"].isin(ids)].copy()
        table["steps"] = table["job"].map(steps.groupby("parent").size()).fillna(0)
        table["step_cpus"] = table["job"].map(
            steps.assign(cpus=steps["cpus"].astype(int)).groupby("parent")["cpus"].max()
        )
        table["mem_mb"] = table["mem"].map(_megabytes)
    else:
        assert run.cluster["jobcomp"] == "jobcomp/filetxt", (
            "without accounting the test reads SLURM's jobcomp/filetxt log "
            "(start_slurm.sh SLURM_ACCOUNTING=none configures it)"
        )
        fields = [
            dict(re.findall(r"(\w+)=(\S*)", line))
            for line in Path(run.cluster["jobcomp_loc"]).read_text().splitlines()
        ]
        table = pd.DataFrame(
            [
                {
                    "job": f["JobId"],
                    "state": f["JobState"],
                    "partition": f["Partition"],
                    "cpus": f["ProcCnt"],
                    "mem_mb": _megabytes(re.search(r"mem=([\d.]+[KMGT]?)", f["Tres"]).group(1)),
                    "limit": f["TimeLimit"],
                    "nodes": f["NodeList"],
                }
                for f in fields
                if f.get("JobId") in run.jobs
            ]
        )
        table["limit"] = table["limit"].map(lambda m: f"{int(m)}:00" if m.isdigit() else m)
    table["minutes"] = table["limit"].map(_minutes)
    table["cpus"] = table["cpus"].astype(int)
    table["log"] = table["job"].map(run.jobs)
    assert sorted(table["job"], key=int) == ids, "SLURM has no record of some jobs"
    return table.set_index("job")


def _assert_same_table(got_path: Path, want_path: Path) -> None:
    got, want = pd.read_csv(got_path), pd.read_csv(want_path)
    assert list(got.columns) == list(want.columns), got_path.name
    assert len(got) == len(want), got_path.name
    for column in got.columns:
        if column in TIMING_COLUMNS:
            continue
        a, b = got[column], want[column]
        if pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b):
            np.testing.assert_allclose(
                a.to_numpy(float), b.to_numpy(float), rtol=TOLERANCE, atol=TOLERANCE,
                equal_nan=True, err_msg=f"{got_path.name}:{column}",
            )  # fmt: skip
        else:
            assert a.fillna("").astype(str).tolist() == b.fillna("").astype(str).tolist(), (
                f"{got_path.name}:{column}"
            )


def test_contract_outputs_exist(slurm_run):
    results = slurm_run.workdir / "results"
    for name in ("samples.csv", "qc.csv", "figures/qc_montage.png"):
        assert (results / name).stat().st_size > 0, name
    for name in ("table1", "table2", "table3", "table4", "verification"):
        assert (results / "tables" / f"{name}.csv").stat().st_size > 0, name
    samples = pd.read_csv(results / "samples.csv")
    assert list(samples.columns[: len(SAMPLE_COLUMNS)]) == list(SAMPLE_COLUMNS)
    assert sorted(samples["sample"]) == sorted(SAMPLES)
    assert (samples["status"] != "failed").all(), samples[["sample", "reason"]]
    for sample in SAMPLES:
        frames = pd.read_csv(results / "frames" / f"{sample}.csv")
        assert list(frames.columns[: len(FRAME_COLUMNS)]) == list(FRAME_COLUMNS)
        mechanics = pd.read_csv(results / "mechanics" / f"{sample}.csv")
        assert list(mechanics.columns[: len(MECHANICS_COLUMNS)]) == list(MECHANICS_COLUMNS)
        assert (results / "pressure" / f"{sample}.csv").stat().st_size > 0
        assert any((results / "qc" / sample).glob("*.png")), sample


def test_results_equal_a_local_run(slurm_run):
    """samples.csv, qc.csv, every table and every per-sample contract CSV match a local
    --cores 2 run of the same samples to 1e-9 (timing columns aside)."""
    got, want = slurm_run.workdir / "results", slurm_run.local / "results"
    names = ["samples.csv", "qc.csv"] + [
        f"tables/{p.name}" for p in sorted((want / "tables").glob("*.csv"))
    ]
    names += [f"{kind}/{s}.csv" for kind in ("frames", "pressure", "mechanics") for s in SAMPLES]
    assert len(names) >= 2 + 5 + 3 * len(SAMPLES)
    for name in names:
        _assert_same_table(got / name, want / name)


def test_jobs_ran_through_slurm_with_the_profiles_resources(slurm_run):
    records = _records(slurm_run)
    assert (records["state"] == "COMPLETED").all(), records
    assert (records["nodes"] != "").all() and (records["nodes"] != "None").all(), records
    if slurm_run.cluster["partition"]:
        # The profile sets no partition: jobs land in the cluster's default one.
        assert (records["partition"] == slurm_run.cluster["partition"]).all(), records
    groups = _profile()["groups"]
    singles = records[records["log"].str.contains("/rule_")]
    assert len(singles) > 0
    for _, row in singles.iterrows():
        rule = re.search(r"/rule_([A-Za-z0-9_]+?)(?:/|$)", row["log"]).group(1)
        assert rule not in groups, f"{rule} should have gone in a group job"
        runtime, mem_mb, cpus = _rule_limits(rule)
        assert row["minutes"] == runtime, (rule, row.to_dict())
        assert row["cpus"] == cpus, (rule, row.to_dict())
        if "mem_mb" in row:
            assert row["mem_mb"] == mem_mb, (rule, row.to_dict())
    grouped = records[records["log"].str.contains("/group_")]
    assert len(grouped) > 0
    for _, row in grouped.iterrows():
        rules = _group_rules(row["log"])
        limits = [_rule_limits(rule) for rule in rules]
        # A group job's limit adds up its rules run one after another, its memory and
        # CPUs the largest layer of rules run side by side (within the profile's cores).
        assert max(r for r, _, _ in limits) <= row["minutes"] <= sum(r for r, _, _ in limits)
        assert row["cpus"] == min(max(c for _, _, c in limits), _profile()["cores"])
        if "mem_mb" in row:
            assert max(m for _, m, _ in limits) <= row["mem_mb"] <= sum(m for _, m, _ in limits)
        if "steps" in row:
            # Inside the allocation every grouped rule of the sample ran as one srun step,
            # each with its own threads.
            assert row["steps"] == len(rules), (rules, row.to_dict())
            assert row["step_cpus"] == max(c for _, _, c in limits), row.to_dict()


def _group_rules(log: str) -> list[str]:
    """The profile's rules of the group a group job's log path names."""
    groups = _profile()["groups"]
    names = [g for g in set(groups.values()) if f"/group_{g}_" in log]
    assert names, log
    name = max(names, key=len)
    return [rule for rule, group in groups.items() if group == name]


def test_one_sample_is_few_cluster_jobs(slurm_run):
    """Per sample: one job per group of the profile (``sample``: demo_sample, segment,
    qc_movie; ``mechanics``: dynamics, summary) and one per
    ungrouped per-sample rule (none); the rest of the jobs are across samples."""
    groups = _profile()["groups"]
    logs = list(slurm_run.jobs.values())
    for name in set(groups.values()):
        assert sum(f"/group_{name}_" in log for log in logs) == len(SAMPLES), (name, logs)
    for sample in SAMPLES:
        singles = sorted(
            re.search(r"/rule_(\w+?)/", log).group(1) for log in logs if f"/{sample}/" in log
        )
        assert singles == sorted(UNGROUPED_PER_SAMPLE), (sample, singles)
    per_sample = len(set(groups.values())) + len(UNGROUPED_PER_SAMPLE)
    across = [log for log in logs if "/rule_" in log and not re.search(r"/rule_\w+/[\w.-]+/", log)]
    assert len(logs) == per_sample * len(SAMPLES) + len(across)
    assert per_sample == 2  # five single jobs per sample without the groups


def test_rerun_submits_nothing(slurm_run):
    result = _run(_slurm_command(slurm_run.workdir, slurm_run.cluster))
    log = result.stdout + result.stderr
    assert "Nothing to be done" in log, log[-3000:]
    assert not SUBMITTED.search(log), log[-3000:]
