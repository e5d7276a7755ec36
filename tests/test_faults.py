"""Fault injection through the CLI: one batch holding every kind of bad input.

Two good demo samples (320x180 px, short movies) are the sources; each fault is derived
from one of them, chosen by a seeded draw. Movies: truncated, zero bytes, garbage bytes
under a video extension, 2 frames, 1x1 px; and three inputs a scientist expects to be
*measured*, not failed: a 16-bit TIFF folder, a folder mixing colour and grey frames
(both hold exactly the source's pixels, so their frames tables must equal the source's),
and a phone movie with a 90-degree display-matrix rotation (measured like its source).
Pressure logs: only a header, binary garbage, volts where counts are configured, a log
whose pressure never rises (each with a good movie: the video results are kept and the
sample is flagged). To keep the batch short (every sample costs six jobs), the three
movies that must be measured carry three of the bad logs: such a sample's one reason
is its log's.

The run exits 0 and builds every across-sample output and the report; every good
sample's per-sample outputs are byte-identical to a clean run of the good samples alone;
every bad sample has one reason, naming its file.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np
import pandas as pd
import pytest
from conftest import run_snakemake, snakemake_command

from cavrheo.synth import demo_sample_table, write_sample
from cavrheo.video import iter_frames

FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
GOOD = ("E_8000_b1", "E_8000_b2")
HEADER = "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"
# fault -> (file under faults/, kind, expected status, words the reason must hold)
MOVIE_FAULTS = {
    "truncated": ("truncated.mp4", "failed", "truncated"),
    "zero_bytes": ("zero.mp4", "failed", "empty file"),
    "garbage": ("garbage.mov", "failed", "cannot open"),
    "two_frames": ("two.mp4", "failed", "no bubble detected"),
    "one_px": ("tiny.avi", "failed", "too small"),
}
GOOD_MOVIES = {"tiff16": "tiff16", "mixed": "mixed", "rotated": "rotated.mov"}
# The log fault each measured movie is paired with (the fourth log gets its source movie).
PAIRED = {"header_only": "tiff16", "binary": "mixed", "volts": "rotated"}
LOG_FAULTS = {
    "header_only": ("header.txt", "flagged", "no data lines"),
    "binary": ("binary.txt", "flagged", "no data lines"),
    "volts": ("volts.txt", "flagged", "pressure.value_unit"),
    "never_rises": ("flat.txt", "flagged", "no inflation"),
}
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


def _ffmpeg(*args) -> None:
    subprocess.run([FFMPEG, "-v", "error", "-y", *map(str, args)], check=True)


def _movie_faults(folder: Path, movie: Path) -> None:
    fast = folder / "fast.mp4"
    _ffmpeg("-i", movie, "-c", "copy", "-movflags", "+faststart", fast)
    data = fast.read_bytes()
    fast.unlink()
    (folder / "truncated.mp4").write_bytes(data[: int(len(data) * 0.55)])
    (folder / "zero.mp4").write_bytes(b"")
    (folder / "garbage.mov").write_bytes(np.random.default_rng(3).bytes(30000))
    _ffmpeg("-i", movie, "-frames:v", "2", "-c:v", "libx264", "-crf", "16", folder / "two.mp4")
    _ffmpeg("-i", movie, "-vf", "scale=1:1", "-c:v", "mjpeg", "-q:v", "2", folder / "tiny.avi")
    # A phone held sideways: same pixels, a display matrix asking for 90 degrees.
    _ffmpeg("-display_rotation", "90", "-i", movie, "-c", "copy", folder / "rotated.mov")
    (folder / "tiff16").mkdir()
    (folder / "mixed").mkdir()
    for index, gray in enumerate(iter_frames(movie)):
        cv2.imwrite(str(folder / "tiff16" / f"f{index}.tif"), gray.astype(np.uint16) * 257)
        image = gray if index % 2 else cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
        cv2.imwrite(str(folder / "mixed" / f"f{index}.png"), image)


def _log_faults(folder: Path, log: Path) -> None:
    (folder / "header.txt").write_text("millis,counts\n")
    (folder / "binary.txt").write_bytes(np.random.default_rng(4).bytes(8000))
    volts, flat = [], []
    for line in log.read_text(encoding="latin-1").splitlines():
        stamp, _, value = line.partition(",")
        if not (stamp.isdigit() and value.strip().isdigit()):
            volts.append(line)
            flat.append(line)
            continue
        volts.append(f"{stamp},{int(value) * 5.0 / 1023:.4f}")
        flat.append(f"{stamp},{102 + (int(stamp) // 7) % 2}")
    (folder / "volts.txt").write_text("\n".join(volts) + "\n", encoding="latin-1")
    (folder / "flat.txt").write_text("\n".join(flat) + "\n", encoding="latin-1")


@pytest.fixture(scope="module")
def fault_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    lab = root / "lab"
    table = demo_sample_table(gels=("E",), rates_ul_min=(8000,), batches=(1, 2), width_px=320)
    rows = {row["sample"]: row for row in table.to_dict("records")}
    rng = np.random.default_rng(20261216)
    faults = [*MOVIE_FAULTS, *LOG_FAULTS]
    source = dict(zip(faults, rng.choice(GOOD, size=len(faults)), strict=True))
    for sample in GOOD:
        write_sample(lab, rows[sample], seed=7, width_px=320, height_px=180)
        (lab / "faults" / sample).mkdir(parents=True)
        _movie_faults(lab / "faults" / sample, lab / rows[sample]["movie"])
        _log_faults(lab / "faults" / sample, lab / rows[sample]["pressure"])
    lines = [HEADER]

    def line(sample, base, movie, log):
        row = rows[base]
        lines.append(
            f"{sample}\t{row['gel']}\t{row['batch']}\t{row['rate_ul_min']}\t{movie}\t{log}"
            f"\t{row['fps']}\t{row['um_per_px']}"
        )

    for sample in GOOD:
        line(sample, sample, rows[sample]["movie"], rows[sample]["pressure"])
    for fault, base in source.items():
        folder = f"faults/{base}"
        if fault in LOG_FAULTS:
            movie = f"{folder}/{GOOD_MOVIES[PAIRED[fault]]}" if fault in PAIRED else None
            log = f"{folder}/{LOG_FAULTS[fault][0]}"
            line(fault, base, movie or rows[base]["movie"], log)
        else:
            line(fault, base, f"{folder}/{MOVIE_FAULTS[fault][0]}", rows[base]["pressure"])
    (lab / "samples.tsv").write_text("\n".join(lines) + "\n")
    fast = root / "fast.yaml"
    fast.write_text("mechanics:\n  level: closed_form\n")

    every = root / "every"
    good = root / "good"
    for work, extra in ((every, ()), (good, (f"only_samples={list(GOOD)}",))):
        work.mkdir()
        # About 80 jobs: minutes on a quiet 2-core machine, more under load, hence the
        # generous timeout (conftest's run_snakemake stops at 15 min).
        result = subprocess.run(
            snakemake_command(
                work, "--cores", "2", "--config", f"data_dir={lab}", *extra, extra_config=fast
            ),
            capture_output=True,
            text=True,
            timeout=2400,
        )
        assert result.returncode == 0, result.stderr[-6000:]
    report = run_snakemake(
        every, "--report", "report.html", "--config", f"data_dir={lab}", extra_config=fast
    )
    assert report.returncode == 0, report.stderr[-4000:]
    return {"every": every, "good": good, "source": source, "lab": lab}


def _without_timings(data: bytes) -> bytes:
    """A JSON side file minus its CPU-time entries (a measurement, never equal twice)."""
    record = json.loads(data)
    return json.dumps({k: v for k, v in record.items() if k != "cpu_s"}).encode()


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
    assert len(samples) == len(GOOD) + len(MOVIE_FAULTS) + len(LOG_FAULTS)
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
