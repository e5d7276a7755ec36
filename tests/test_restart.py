"""A run killed mid-way and started again redoes only the unfinished jobs.

The run is interrupted as a user's Ctrl-C does it (SIGINT to the whole process group,
the running job scripts included) as soon as Snakemake reports a finished
segmentation; the restart, with the same command and the workflow's default profile
(rerun-incomplete), must not plan that job again and must finish. (After a SIGKILL or a
power cut Snakemake leaves its lock: `snakemake --unlock` first, as the README says.)
The demo is drawn at 320x180 px with closed-form mechanics: the restart logic does not
depend on the frame size or the mechanics level, and the run costs half as much.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time

from conftest import WITHOUT_VERIFICATION, snakemake_command

ONLY = "only_samples=[E_1000_b1]"  # one sample: after its segmentation, its chain is left
SMALL = "demo:\n  width_px: 320\n  height_px: 180\nmechanics:\n  level: closed_form\n"


def _jobs(text: str) -> dict[str, tuple[str, str]]:
    """jobid -> (rule, sample) from Snakemake's job announcements."""
    jobs = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", text):
        rule = re.match(r"(?:local)?rule (\w+):", block.strip())
        jobid = re.search(r"jobid: (\d+)", block)
        sample = re.search(r"wildcards: sample=([\w.-]+)", block)
        if rule and jobid:
            jobs[jobid.group(1)] = (rule.group(1), sample.group(1) if sample else "")
    return jobs


def _command(workdir, *args: str) -> list[str]:
    small = workdir / "small.yaml"  # beside the results, read by no rule
    small.write_text(SMALL)
    return snakemake_command(
        workdir, "--cores", "2", *WITHOUT_VERIFICATION, *args, "--config", ONLY,
        extra_config=small, profile=True,
    )  # fmt: skip


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupted_run(workdir) -> tuple[str, subprocess.CompletedProcess]:
    """Start the run, SIGINT it at its first finished segmentation; (that sample, the
    dry run of the restart)."""
    process = subprocess.Popen(
        _command(workdir),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # A suite started in the background of a non-interactive shell (`cmd &`, nohup)
        # inherits SIGINT ignored, and Python then leaves it ignored: the Ctrl-C below
        # would reach no process, and the run would finish its chain ("Nothing to be
        # done" on the restart). Ctrl-C as a user's terminal delivers it: default action.
        preexec_fn=_sigint_default,
    )
    log, finished = "", None
    deadline = time.monotonic() + 300
    try:
        for line in process.stderr:
            log += line
            match = re.search(r"Finished jobid: (\d+) \(Rule: segment\)", line)
            if match:
                finished = match.group(1)
                break
            assert time.monotonic() < deadline, "no segmentation finished in time"
    finally:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            raise
    assert finished is not None, log[-3000:]
    restart = subprocess.run(
        _command(workdir, "-n"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert restart.returncode == 0, restart.stderr[-3000:]
    return _jobs(log)[finished][1], restart


def test_killed_run_restarts_where_it_stopped(tmp_path):
    # Snakemake's log can lag behind its jobs: the SIGINT sent at the first "Finished
    # ... segment" line has (rarely, seen 4 times in ~30 suites) landed after the last
    # job, and the restart then has "Nothing to be done". That says nothing about the
    # restart logic, so the scene is played once more in a fresh folder; a second such
    # landing, or any other outcome, is judged as it is.
    for attempt in range(2):
        workdir = tmp_path / f"run{attempt}"
        workdir.mkdir()
        done_sample, restart = _interrupted_run(workdir)
        if "Nothing to be done" not in restart.stdout + restart.stderr:
            break
    planned = set(_jobs(restart.stdout).values())
    assert ("segment", done_sample) not in planned, "a finished job was planned again"
    assert ("demo_sample", done_sample) not in planned
    assert ("dynamics", done_sample) in planned, (
        "the unfinished rest of the chain is missing: "
        + restart.stdout[-2000:]
        + restart.stderr[-2000:]
    )

    final = subprocess.run(
        _command(workdir),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert final.returncode == 0, final.stderr[-3000:]
    assert (workdir / "results" / "samples.csv").exists()
