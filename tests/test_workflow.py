"""End to end through the CLI: the demo on a few samples, the contract, the truth, re-runs.

The workflow generates its own demo folder (``cavrheo.synth``) and analyses it like a
lab folder; the ground truth written beside the data is read only here.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import av
import numpy as np
import pandas as pd
import pytest
from conftest import DEMO_ONLY, DEMO_SAMPLES, run_snakemake

from cavrheo.contract import (
    FRAME_COLUMNS,
    MECHANICS_COLUMNS,
    MECHANICS_MODELS,
    PRESSURE_COLUMNS,
    SAMPLE_COLUMNS,
    VERIFICATION_COLUMNS,
)

SAMPLES, ONLY = DEMO_SAMPLES, DEMO_ONLY


def _plan(result) -> dict[str, int]:
    """Rule -> job count from a dry run's "Job stats" table."""
    stats = result.stdout.split("Job stats:")[-1]
    counts = {}
    for line in stats.splitlines():
        match = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if match and match.group(1) != "total":
            counts[match.group(1)] = int(match.group(2))
    return counts


def _planned_samples(result) -> set[str]:
    return set(re.findall(r"wildcards: sample=([\w.-]+)", result.stdout))


# demo_run (conftest, session-scoped): one full run of the workflow on SAMPLES.


def test_contract_files_and_columns(demo_run):
    results = demo_run / "results"
    samples = pd.read_csv(results / "samples.csv")
    assert list(samples.columns[: len(SAMPLE_COLUMNS)]) == list(SAMPLE_COLUMNS)
    assert sorted(samples["sample"]) == sorted(SAMPLES)
    assert set(samples["status"]) <= {"ok", "flagged", "failed"}
    for sample in SAMPLES:
        frames = pd.read_csv(results / "frames" / f"{sample}.csv")
        assert list(frames.columns[: len(FRAME_COLUMNS)]) == list(FRAME_COLUMNS)
        assert frames["frame"].tolist() == list(range(len(frames))), "a frame row is missing"
        np.testing.assert_allclose(frames["time_s"], frames["frame"] / 240.0)
        pressure = pd.read_csv(results / "pressure" / f"{sample}.csv")
        assert list(pressure.columns[:2]) == list(PRESSURE_COLUMNS)
        mechanics = pd.read_csv(results / "mechanics" / f"{sample}.csv")
        assert list(mechanics.columns[: len(MECHANICS_COLUMNS)]) == list(MECHANICS_COLUMNS)
        assert set(mechanics["model"]) <= set(MECHANICS_MODELS)
        assert len(list((results / "qc" / sample).glob("*.png"))) >= 1
        # The QC overlay movie: H.264, the growth window plus 6 frames either side.
        meta = json.loads((results / "frames" / f"{sample}.json").read_text())
        # the demo's movies drop no frame: their stamps agree with the index
        assert meta["clock"]["source"] == "pts" and meta["clock"]["n_missing_slots"] == 0
        with av.open(str(results / "qc" / f"{sample}.mp4")) as movie:
            assert movie.streams.video[0].codec_context.name == "h264"
            n = sum(1 for _ in movie.decode(video=0))
        last = min(meta["collapse_frame"] + 6, len(frames) - 1)
        assert n == last - max(meta["onset_frame"] - 6, 0) + 1, sample
    for name in ("table1", "table2", "table3", "table4"):
        assert (results / "tables" / f"{name}.csv").stat().st_size > 0
    table3 = pd.read_csv(results / "tables" / "table3.csv")
    for column in ("gel", "rate_ul_min", "n", "pc_kpa_mean", "pc_kpa_sd", "gc_j_m2_mean"):
        assert column in table3.columns
    verification = pd.read_csv(results / "tables" / "verification.csv")
    assert list(verification.columns[: len(VERIFICATION_COLUMNS)]) == list(VERIFICATION_COLUMNS)
    assert (results / "qc.csv").exists()
    assert (results / "figures" / "qc_montage.png").stat().st_size > 0


def test_recovers_ground_truth(demo_run):
    """Pc, R0, R1, tau and t_init against the generator's truth.

    Tolerances: Pc 0.3 kPa (about one ADC count, 0.25 kPa, plus the local-fit error);
    R0, R1 within 3 % and tau within 6 % (the issue's goals are 2 % and 5 %; a margin for
    the few frames of the fastest E samples); t_init within 20 ms (the alignment is good
    to about a frame, 4.2 ms, plus the start-of-inflation estimate on a slow ramp).
    """
    samples = pd.read_csv(demo_run / "results" / "samples.csv").set_index("sample")
    truth_dir = demo_run / "results" / "demo" / "truth" / "samples"
    for sample in SAMPLES:
        truth = json.loads((truth_dir / f"{sample}.json").read_text())
        got = samples.loc[sample]
        assert got["status"] != "failed", got["reason"]
        assert abs(got["pc_kpa"] - truth["pc_kpa"]) < 0.3, sample
        assert abs(got["gc_j_m2"] / truth["gc_j_m2"] - 1) < 0.05, sample
        assert abs(got["t_init_s"] - truth["t_init_s"]) < 0.020, sample
        assert abs(got["r0_mm"] / truth["r0_mm"] - 1) < 0.03, sample
        assert abs(got["r1_mm"] / truth["r1_mm"] - 1) < 0.03, sample
        assert abs(got["tau_ms"] / truth["tau_ms"] - 1) < 0.06, sample
        assert got["ar_turn_kind"] == truth["ar_turn_kind"], sample


def test_second_run_has_nothing_to_do(demo_run):
    result = run_snakemake(demo_run, "-n", "--cores", "2", "--config", ONLY, check=True)
    assert "Nothing to be done" in result.stdout + result.stderr


def test_editing_youngs_modulus_reruns_only_gc_and_tables(demo_run, tmp_path):
    extra = tmp_path / "stiffer.yaml"
    extra.write_text("gels:\n  E:\n    youngs_modulus_kpa: 14.0\n")
    result = run_snakemake(
        demo_run, "-n", "--cores", "2", "--config", ONLY, extra_config=extra, check=True
    )
    plan = _plan(result)
    # The summary job (Gc) also runs the rheometry, which reads the compression E
    # (E_nic against it, Pc_elastic) as well; the mechanics do not read E.
    allowed = {"summary", "rheometry_figures", "tables", "figures", "all"}
    assert set(plan) <= allowed, plan
    assert plan.get("summary") == 2, plan  # the two E samples
    assert _planned_samples(result) == {"E_0500_b1", "E_4000_b2"}


def test_deleting_frames_reruns_only_that_sample(demo_run, tmp_path):
    workdir = tmp_path / "copy"
    shutil.copytree(demo_run, workdir, symlinks=True)
    (workdir / "results" / "frames" / "E_4000_b2.csv").unlink()
    result = run_snakemake(workdir, "-n", "--cores", "2", "--config", ONLY, check=True)
    plan = _plan(result)
    # The dynamics job reads the frames; its pressure stage (milliseconds) comes along.
    assert plan.get("segment") == 1 and plan.get("dynamics") == 1, plan
    assert "demo_sample" not in plan
    assert _planned_samples(result) == {"E_4000_b2"}


def test_html_report_is_self_contained(demo_run):
    result = run_snakemake(
        demo_run, "--report", "results/report.html", "--config", ONLY, check=True
    )
    report = demo_run / "results" / "report.html"
    assert report.stat().st_size > 100_000, result.stderr[-2000:]
    text = report.read_text(errors="ignore")
    for name in ("table3.csv", "pc_gc_tinit_vs_rate.png", "qc_montage.png", "E_0500_b1", ".mp4"):
        assert name in text, f"{name} missing from the report"


@pytest.mark.parametrize(
    "setting", ["mechanics: {level: closed_form}", "mechanics: {use_fitted_materials: true}"]
)
def test_mechanics_settings_rerun_only_mechanics(demo_run, tmp_path, setting):
    """Forcing a level or feeding the fitted materials re-runs the mechanics (the
    dynamics job: its pressure, clock and growth stages, milliseconds, come along) and
    what reads it, for every sample, and nothing upstream."""
    extra = tmp_path / "mechanics.yaml"
    extra.write_text(setting + "\n")
    result = run_snakemake(
        demo_run, "-n", "--cores", "2", "--config", ONLY, extra_config=extra, check=True
    )
    plan = _plan(result)
    assert plan.get("dynamics") == len(SAMPLES), plan
    # The rheometry (in the summary job) compares the balance with the mechanics' FE
    # wall stress.
    allowed = {"dynamics", "summary", "rheometry_figures", "tables", "figures", "all"}
    assert set(plan) <= allowed, plan


def test_rheometry_outputs(demo_run):
    """E_nic in samples.csv is the finite-size criterion applied to the sample's Pc,
    Table 5 and the rheometry figures exist, the verification rows pass."""
    from cavrheo.rheometry import Criterion, cavitation_modulus

    results = demo_run / "results"
    samples = pd.read_csv(results / "samples.csv").set_index("sample")
    for sample in SAMPLES:
        row = samples.loc[sample]
        expected = cavitation_modulus(row["pc_kpa"], Criterion(150e-6, 7e-3, 0.072))
        assert row["e_nic_kpa"] == pytest.approx(expected.e_nic_kpa, rel=1e-9), sample
        assert np.isfinite(row["eta_fit_pa_s"]) and np.isfinite(row["closure_rms_kpa"])
        assert row["rheometry_status"] in ("ok", "flagged")
    table5 = pd.read_csv(results / "tables" / "table5.csv")
    for column in ("e_nic_kpa_mean", "mu_fit_kpa_mean", "eta_fit_pa_s_mean", "closure_rms_kpa_sd"):
        assert column in table5.columns
    assert "Table 5" in (results / "tables" / "tables.md").read_text()
    for name in ("rheometry_vs_rate", "balance_closure", "sphere_vs_axisym"):
        assert (results / "figures" / f"{name}.png").stat().st_size > 0
    verification = pd.read_csv(results / "tables" / "verification.csv").set_index("check")
    for check in (
        "criterion_limit_5mu_over_2_fe_1d",
        "finite_size_criterion_b_over_a_5_fe_1d",
        "finite_size_criterion_b_over_a_10_fe_1d",
        "finite_size_criterion_b_over_a_50_fe_1d",
        "eta_recovery_fe_1d_history",
    ):
        assert verification.loc[check, "rel_error"] < 1e-2, check


def test_manifests_rerun_every_reader_of_a_changed_file(demo_run, tmp_path, monkeypatch):
    """Readers of several of a job's files (summary, qc_movie, tables, figures, rheometry
    figures) declare the job's manifest (``cavrheo.io.write_manifest``), not each file.
    A producer re-run that rewrites one file differently rewrites its manifest
    differently, so every reader re-runs (Snakemake's mtime trigger skips an input that
    is newer but of the same checksum); a re-run that rewrites the same bytes re-runs
    no reader."""
    from cavrheo.io import manifest_paths, write_manifest

    workdir = tmp_path / "copy"
    shutil.copytree(demo_run, workdir, symlinks=True)
    monkeypatch.chdir(workdir)  # manifests list paths relative to the working directory
    sample = "VE_8000_b3"
    jobs = {
        "segment": {"frames", "meta", "outlines"},
        "dynamics": {
            "pressure",
            "pressure_meta",
            "align",
            "kinetics",
            "mechanics",
            "mechanics_meta",
        },
        "summary": {"summary", "rheometry", "balance", "sphericity"},
    }
    manifests = {job: Path("results/manifests") / job / f"{sample}.json" for job in jobs}
    files = {job: manifest_paths(path) for job, path in manifests.items()}
    for job, names in jobs.items():
        assert set(files[job]) == names, job  # every output of the job but the folders
        assert all(path.is_file() for path in files[job].values()), job

    def rewrite(job, name, text):
        """What a re-run of ``job`` that writes ``text`` to its file ``name`` leaves."""
        before = manifests[job].read_bytes()
        files[job][name].write_text(text)
        write_manifest(manifests[job], files[job])  # what the job's script does last
        return manifests[job].read_bytes() != before

    def plan():
        result = run_snakemake(workdir, "-n", "--cores", "2", "--config", ONLY, check=True)
        return _plan(result), _planned_samples(result), result.stdout + result.stderr

    # The same bytes again (a re-run that changed nothing): newer files, no reader re-runs.
    text = files["summary"]["sphericity"].read_text()
    assert not rewrite("summary", "sphericity", text)
    assert "Nothing to be done" in plan()[2]
    # The sphericity table (read only by the rheometry figures) changed.
    assert rewrite("summary", "sphericity", text + text.splitlines()[-1] + "\n")
    jobs_planned, _, _ = plan()
    assert "rheometry_figures" in jobs_planned and "tables" in jobs_planned, jobs_planned
    assert not {"segment", "dynamics", "summary", "qc_movie"} & set(jobs_planned), jobs_planned
    # The growth fit (read by the summary and the figures) changed.
    kinetics = json.loads(files["dynamics"]["kinetics"].read_text())
    assert rewrite("dynamics", "kinetics", json.dumps({**kinetics, "edited": 1}))
    jobs_planned, samples, _ = plan()
    assert jobs_planned.get("summary") == 1 and "dynamics" not in jobs_planned, jobs_planned
    assert {"figures", "tables", "rheometry_figures"} <= set(jobs_planned), jobs_planned
    assert samples == {sample}
    # The movie's side file (read by dynamics directly, summary and qc_movie through
    # the segment manifest) changed.
    meta = json.loads(files["segment"]["meta"].read_text())
    assert rewrite("segment", "meta", json.dumps({**meta, "edited": 1}))
    jobs_planned, samples, _ = plan()
    for job in ("dynamics", "summary", "qc_movie"):
        assert jobs_planned.get(job) == 1, jobs_planned
    assert "segment" not in jobs_planned and samples == {sample}
