"""Fault injection through the CLI: one batch holding every kind of bad input.

The batch is the small lab of tests/faultlab.py (session fixture ``fault_lab``): two good
demo samples and, derived from them, movies that must fail (truncated, zero bytes,
garbage bytes under .mov and under .mp4, 2 frames, 1x1 px), movies that must be measured
(a 16-bit TIFF folder and a folder mixing colour and grey frames, both holding exactly
the source's pixels, so their frames tables must equal the source's; a phone movie with a
90-degree display-matrix rotation), bad pressure logs (only a header, binary garbage,
volts where counts are configured, a log whose pressure never rises) and a movie without
any log; and a good sample whose movie and log are symlinks in folders named with spaces
and non-ASCII letters, the lab and the working directory reached through such symlinks
too. Bad input never crashes the batch and never loses data:

The run exits 0 and builds every across-sample output and the report; every good
sample's per-sample outputs are byte-identical to a clean run of the good samples alone
(session fixture ``good_run``); every bad sample has one reason, naming its file; the
video results of a sample with a bad or missing log are kept, and so are the frames a
truncated movie decoded before its cut; awkward paths change no byte of a result.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pandas as pd
import pytest
from conftest import WITHOUT_VERIFICATION, run_snakemake, snakemake_command
from faultlab import GOOD, LOG_FAULTS, MOVIE_FAULTS, NO_LOG, PAIRED, PATHS

PER_SAMPLE = (
    "frames/{s}.csv",
    "frames/{s}.json",
    "pressure/{s}.csv",
    "pressure/{s}.json",
    "align/{s}.json",
    "kinetics/{s}.json",
    "samples/{s}.json",
    "mechanics/{s}.csv",
    "mechanics/{s}.json",
)


@pytest.fixture(scope="module")
def fault_runs(fault_lab, good_run, tmp_path_factory):
    fast = fault_lab.fast
    root = tmp_path_factory.mktemp("every")
    # The lab and the working directory are reached through symlinks named with spaces
    # and non-ASCII letters (the verification table, which reads no input, is left out).
    lab = root / "Labor Daten – Müller ü"
    lab.symlink_to(fault_lab.lab)
    every = root / "Arbeits Ordner ø"
    every.mkdir()
    work = root / "work link"
    work.symlink_to(every)
    config = ("--config", f"data_dir={lab}")
    # About 60 jobs: minutes on a quiet 2-core machine, more under load, hence the
    # generous timeout (conftest's run_snakemake stops at 15 min).
    result = subprocess.run(
        snakemake_command(work, "--cores", "2", *WITHOUT_VERIFICATION, *config, extra_config=fast),
        capture_output=True,
        text=True,
        timeout=2400,
    )
    assert result.returncode == 0, result.stderr[-6000:]
    report = run_snakemake(
        work, "--report", "report.html", *WITHOUT_VERIFICATION, *config, extra_config=fast
    )
    assert report.returncode == 0, report.stderr[-4000:]
    return {"every": every, "good": good_run, "source": fault_lab.source, "lab": lab}


def _without_timings(data: bytes) -> bytes:
    """A JSON side file minus its CPU-time entries (a measurement, never equal twice) and
    the input's path as the run was given it (this run reaches the lab by another name)."""
    record = json.loads(data)
    return json.dumps(
        {k: v for k, v in record.items() if k not in ("cpu_s", "movie", "log")}
    ).encode()


def test_good_samples_are_byte_identical_to_a_clean_run(fault_runs):
    for sample in GOOD:
        for pattern in PER_SAMPLE:
            name = pattern.format(s=sample)
            mixed = (fault_runs["every"] / "results" / name).read_bytes()
            clean = (fault_runs["good"] / "results" / name).read_bytes()
            if name.endswith(".json"):
                mixed, clean = _without_timings(mixed), _without_timings(clean)
            assert mixed == clean, f"{name} differs between the mixed and the clean run"
        qc_mixed = sorted((fault_runs["every"] / "results" / "qc" / sample).iterdir())
        qc_clean = sorted((fault_runs["good"] / "results" / "qc" / sample).iterdir())
        assert [p.read_bytes() for p in qc_mixed] == [p.read_bytes() for p in qc_clean]


def test_every_across_sample_output_and_the_report_exist(fault_runs):
    results = fault_runs["every"] / "results"
    samples = pd.read_csv(results / "samples.csv")
    assert len(samples) == len(GOOD) + len(MOVIE_FAULTS) + len(LOG_FAULTS) + 2
    for name in (
        "qc.csv",
        "tables/table3.csv",
        "tables/table4.csv",
        "figures/qc_montage.png",
        "figures/pc_gc_tinit_vs_rate.png",
        "figures/ar_vs_deborah.png",
    ):
        assert (results / name).stat().st_size > 0, name
    assert (fault_runs["every"] / "report.html").stat().st_size > 100_000


def test_every_bad_sample_has_one_reason_naming_its_file(fault_runs):
    samples = pd.read_csv(fault_runs["every"] / "results" / "samples.csv").set_index("sample")
    qc = pd.read_csv(fault_runs["every"] / "results" / "qc.csv").set_index("sample")
    for fault, (name, status, words) in {**MOVIE_FAULTS, **LOG_FAULTS}.items():
        row = samples.loc[fault]
        reason = row["reason"]
        assert row["status"] == status, (fault, row["status"], reason)
        assert f"faults/{fault_runs['source'][fault]}/{name}" in reason, (fault, reason)
        assert words in reason, (fault, reason)
        assert "; " not in reason, f"{fault}: more than one reason: {reason}"
        assert qc.loc[fault, "reason"] == reason
    for fault in LOG_FAULTS:
        assert np.isfinite(samples.loc[fault, "r0_mm"]), f"{fault}: video results lost"
    # A movie without any log: flagged, its video results kept.
    no_log = samples.loc[NO_LOG]
    assert no_log["status"] == "flagged" and no_log["reason"] == "no pressure log", no_log
    assert qc.loc[NO_LOG, "reason"] == "no pressure log"
    assert np.isfinite(no_log["r0_mm"]), "video results lost for want of a log"
    # The truncated movie names the frames it held; the rows decoded before the cut stay.
    assert "frames decoded" in samples.loc["truncated", "reason"]
    frames = pd.read_csv(fault_runs["every"] / "results" / "frames" / "truncated.csv")
    assert len(frames) > 0, "frames decoded before the truncation were lost"
    for sample in GOOD:
        assert samples.loc[sample, "status"] in ("ok", "flagged"), samples.loc[sample, "reason"]
        assert np.isfinite(samples.loc[sample, "pc_kpa"]), sample


def test_inputs_a_scientist_expects_measured_are_measured(fault_runs):
    results = fault_runs["every"] / "results"
    samples = pd.read_csv(results / "samples.csv").set_index("sample")
    for log_fault, movie in PAIRED.items():
        base = fault_runs["source"][log_fault]
        meta = json.loads((results / "frames" / f"{log_fault}.json").read_text())
        assert meta["status"] == "ok", f"{movie} movie not measured: {meta['reason']}"
        for column in ("r0_mm", "r1_mm", "tau_ms"):
            assert samples.loc[log_fault, column] == pytest.approx(
                samples.loc[base, column], rel=0.02
            ), (movie, column)
        if movie in ("tiff16", "mixed"):  # the very same pixels as the source movie
            mine = pd.read_csv(results / "frames" / f"{log_fault}.csv")
            theirs = pd.read_csv(results / "frames" / f"{base}.csv")
            pd.testing.assert_frame_equal(mine, theirs)
        else:  # turned by its display matrix: a portrait movie
            assert (meta["rotation_deg"], meta["width_px"], meta["height_px"]) == (90, 180, 320)


def test_spaces_non_ascii_and_symlinks_everywhere(fault_runs):
    # The lab folder, the working directory, the movie's and the log's folders have
    # spaces and non-ASCII names; the lab, the working directory and both files are
    # symlinks. The sample is measured exactly as its source from plain paths.
    results, source = fault_runs["every"] / "results", GOOD[0]
    samples = pd.read_csv(results / "samples.csv").set_index("sample")
    assert samples.loc[PATHS, "status"] == "ok", samples.loc[PATHS, "reason"]
    expected = pd.read_csv(fault_runs["good"] / "results" / "samples.csv").set_index("sample")
    for column in ("pc_kpa", "r0_mm", "r1_mm", "tau_ms", "t_init_s"):
        assert samples.loc[PATHS, column] == expected.loc[source, column], column
    for folder in ("frames", "pressure", "mechanics"):
        mine = (results / folder / f"{PATHS}.csv").read_bytes()
        assert mine == (fault_runs["good"] / "results" / folder / f"{source}.csv").read_bytes()
