"""Interruption, concurrency and unwritable outputs, through the CLI.

- A second run started in a working directory whose run is still going gets
  Snakemake's lock message, runs nothing and changes no file.
- A SIGKILL of the whole run (Snakemake and its job scripts: what a crash or a power cut
  does) leaves the lock; `--unlock` and the same command again redo only the jobs that
  had not finished. That run stopped by a Ctrl-C (SIGINT to the process group) releases
  the lock, the same command again plans only what is left, and the run completes.
- A job that cannot write its output fails with a message naming the file, and leaves
  no partial file that a later run could take for a result. As root a read-only folder
  does not stop a write, and `chattr +i` needs a capability containers lack; a file-size
  limit (RLIMIT_FSIZE, what a full disk or a quota does to a writer) binds root too.
  Lifting it, the same command redoes only what failed.
"""

from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import WITHOUT_VERIFICATION, snakemake_command

from cavrheo.synth import demo_sample_table, write_sample

SHEET_HEADER = "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"


def small_lab(root: Path, batches=(1, 2)) -> Path:
    """Short 320x180 demo samples (E gel, 8000 ul/min) and their sheet."""
    table = demo_sample_table(gels=("E",), rates_ul_min=(8000,), batches=batches, width_px=320)
    lines = [SHEET_HEADER]
    for row in table.to_dict("records"):
        write_sample(root, row, seed=7, width_px=320, height_px=180)
        lines.append(
            "\t".join(
                str(row[c])
                for c in ("sample", "gel", "batch", "rate_ul_min", "movie", "pressure", "fps")
            )
            + f"\t{row['um_per_px']}"
        )
    (root / "samples.tsv").write_text("\n".join(lines) + "\n")
    return root


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("interrupt")
    fast = root / "fast.yaml"
    fast.write_text("mechanics:\n  level: closed_form\n")
    return small_lab(root / "lab"), fast


def _command(work: Path, lab: Path, fast: Path, *args: str, only: str = "") -> list[str]:
    config = [f"data_dir={lab}"] + ([f"only_samples=[{only}]"] if only else [])
    return snakemake_command(
        work, "--cores", "2", *WITHOUT_VERIFICATION, *args, "--config", *config,
        extra_config=fast, profile=True,
    )  # fmt: skip


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """mtime and size of every result file. Left out: logs and benchmark records (a job
    still running appends to its own) and hidden files (a running job's temporary file,
    renamed into place when complete; Snakemake's directory timestamps)."""
    snapshot = {}
    for path in folder.rglob("*"):
        name = path.relative_to(folder)
        if name.parts[0] in ("logs", "benchmarks") or path.name.startswith("."):
            continue
        try:
            stat = path.stat()
        except FileNotFoundError:  # renamed away by the running job meanwhile
            continue
        if path.is_file():
            snapshot[str(name)] = (stat.st_mtime_ns, stat.st_size)
    return snapshot


def _finished(text: str) -> set[tuple[str, str]]:
    """(rule, sample) of every job Snakemake reported finished in ``text``."""
    jobs, done = {}, set()
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", text):
        rule = re.match(r"(?:local)?rule (\w+):", block.strip())
        jobid = re.search(r"jobid: (\d+)", block)
        sample = re.search(r"wildcards: sample=([\w.-]+)", block)
        if rule and jobid:
            jobs[jobid.group(1)] = (rule.group(1), sample.group(1) if sample else "")
    for jobid in re.findall(r"Finished jobid: (\d+)", text):
        if jobid in jobs:
            done.add(jobs[jobid])
    return done


def _planned(text: str) -> set[tuple[str, str]]:
    planned = set()
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", text):
        rule = re.match(r"(?:local)?rule (\w+):", block.strip())
        sample = re.search(r"wildcards: sample=([\w.-]+)", block)
        if rule:
            planned.add((rule.group(1), sample.group(1) if sample else ""))
    return planned


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_until(command: list[str], pattern: str, **popen) -> tuple[subprocess.Popen, str]:
    """Start ``command`` in its own process group; read its log until a line matches
    ``pattern`` (5 min at most). The running process and the log read so far."""
    process = subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **popen,
    )
    log = ""
    deadline = time.monotonic() + 300
    try:
        for line in process.stderr:
            log += line
            if re.search(pattern, line):
                break
            assert time.monotonic() < deadline, f"no line {pattern!r} in time"
    except BaseException:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=60)
        raise
    return process, log


def _ctrl_c_at_first_finished_job(command: list[str]) -> set[tuple[str, str]]:
    """Run ``command``, SIGINT its process group at its first finished job; the (rule,
    sample) of every job it reported finished."""
    # A suite started in the background of a non-interactive shell (`cmd &`, nohup)
    # inherits SIGINT ignored, and Python then leaves it ignored: the Ctrl-C below would
    # reach no process. Ctrl-C as a user's terminal delivers it: default action.
    process, log = _start_until(command, r"Finished jobid: \d+", preexec_fn=_sigint_default)
    os.killpg(process.pid, signal.SIGINT)
    try:
        process.wait(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        raise
    log += process.stderr.read()
    finished = _finished(log)
    assert finished, log[-3000:]
    return finished


def test_second_run_is_locked_out_and_sigkill_resumes_after_unlock(lab, tmp_path):
    data, fast = lab
    first, log = _start_until(
        _command(tmp_path, data, fast), r"Finished jobid: \d+ \(Rule: segment\)"
    )
    try:
        # The run is going: a second one in the same folder must stop at the lock. The
        # first run is paused meanwhile (it keeps its lock), so that any change to a
        # result file can only come from the second run.
        os.killpg(first.pid, signal.SIGSTOP)
        before = _snapshot(tmp_path / "results")
        second = subprocess.run(
            _command(tmp_path, data, fast), capture_output=True, text=True, timeout=300
        )
        assert second.returncode != 0
        assert "cannot be locked" in second.stderr, second.stderr[-2000:]
        assert "rule segment:" not in second.stdout + second.stderr, "the second run ran jobs"
        after = _snapshot(tmp_path / "results")
        assert all(after.get(name) == stamp for name, stamp in before.items()), (
            "the locked-out run changed a file"
        )
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=60)
        log += first.stderr.read()
    done = _finished(log)
    assert ("segment", "E_8000_b1") in done or ("segment", "E_8000_b2") in done
    kept = _snapshot(tmp_path / "results")

    locked = subprocess.run(
        _command(tmp_path, data, fast), capture_output=True, text=True, timeout=300
    )
    assert locked.returncode != 0 and "cannot be locked" in locked.stderr, "stale lock lost"
    assert "--unlock" in locked.stderr, "the message does not say what to do"
    unlock = subprocess.run(
        _command(tmp_path, data, fast, "--unlock"), capture_output=True, text=True, timeout=300
    )
    assert unlock.returncode == 0, unlock.stderr[-2000:]
    plan = subprocess.run(
        _command(tmp_path, data, fast, "-n"), capture_output=True, text=True, timeout=300
    )
    assert plan.returncode == 0, plan.stderr[-3000:]
    planned = _planned(plan.stdout)
    assert not (planned & done), f"finished jobs planned again: {planned & done}"
    assert ("tables", "") in planned

    # The resumed run is stopped as a user's Ctrl-C does it (SIGINT to the whole process
    # group, the running job scripts included) at its first finished job: Snakemake
    # releases its lock, and the same command plans only what is still to do.
    interrupted = _ctrl_c_at_first_finished_job(_command(tmp_path, data, fast))
    plan = subprocess.run(
        _command(tmp_path, data, fast, "-n"), capture_output=True, text=True, timeout=300
    )
    assert plan.returncode == 0, plan.stderr[-3000:]
    planned = _planned(plan.stdout)
    again = planned & (done | interrupted)
    assert not again, f"finished jobs planned again: {again}"
    assert ("tables", "") in planned
    final = subprocess.run(
        _command(tmp_path, data, fast), capture_output=True, text=True, timeout=900
    )
    assert final.returncode == 0, final.stderr[-3000:]
    samples = pd.read_csv(tmp_path / "results" / "samples.csv")
    assert list(samples["status"]) == ["ok", "ok"], samples[["sample", "reason"]]
    for rule, sample in done:
        if rule in ("segment", "dynamics"):
            name = {"segment": "frames", "dynamics": "pressure"}[rule] + f"/{sample}.csv"
            assert _snapshot(tmp_path / "results")[name] == kept[name], f"{name} was redone"


# 64 kB: the segmentation's QC frames (~50 kB), the QC movie, the dynamics' tables and the
# small figures fit; the figures job's largest figure (~70 kB) does not.
def _limit_file_size(limit: int):
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def test_job_that_cannot_write_fails_naming_the_file_and_leaves_nothing(lab, tmp_path):
    data, fast = lab
    command = _command(tmp_path, data, fast, only="E_8000_b1")
    limited = subprocess.run(
        command, capture_output=True, text=True, timeout=900, preexec_fn=_limit_file_size(64_000)
    )
    assert limited.returncode != 0, "files over the size limit were written"
    assert "File too large" in limited.stderr, limited.stderr[-3000:]
    assert re.search(r"cannot write \S*results/\S+", limited.stderr), "the file is not named"
    results = tmp_path / "results"
    leftovers = [p for p in results.rglob(".*") if not p.name.startswith(".snakemake")]
    assert leftovers == [], f"partial temporary files left: {leftovers}"
    failed = set(re.findall(r"Error in rule (\w+):", limited.stderr))
    assert failed, limited.stderr[-3000:]
    outputs = {
        "segment": ["frames/E_8000_b1.csv", "qc/E_8000_b1"],
        "figures": ["figures/pressure_traces.png", "figures/samples"],
        "qc_montage": ["figures/qc_montage.png"],
    }
    for rule in failed:
        for name in outputs.get(rule, []):
            assert not (results / name).exists(), f"{rule} failed but left {name}"
    kept, done = _snapshot(results), _finished(limited.stderr)
    assert done, "no job finished under the limit"

    final = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert final.returncode == 0, final.stderr[-3000:]
    rerun = _finished(final.stderr)
    assert {rule for rule, _ in rerun} >= failed
    assert not (rerun & done), f"jobs finished under the limit were redone: {rerun & done}"
    now = _snapshot(results)
    for rule, name in (("segment", "frames/E_8000_b1.csv"), ("dynamics", "pressure/E_8000_b1.csv")):
        if (rule, "E_8000_b1") in done:
            assert now[name] == kept[name], f"{name} was redone"
    assert (results / "figures" / "qc_montage.png").stat().st_size > 0
