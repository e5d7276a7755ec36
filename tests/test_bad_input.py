"""Bad input never crashes the batch and never loses data.

A lab folder with one good sample, one without a pressure log, one truncated movie (moov
atom first, so it opens cleanly and reports its full frame count) and one file of junk
bytes named .mp4: the run completes, every row reaches samples.csv, the bad ones with a
status and a reason naming the file.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pandas as pd
from conftest import run_snakemake

from cavrheo.synth import demo_sample_table, write_sample


def _lab_folder(root: Path) -> Path:
    table = demo_sample_table(gels=("E", "VE"), rates_ul_min=(2000,), batches=(1,))
    for row in table.to_dict("records"):
        write_sample(root, row, seed=7)
    good = root / "movies" / "E_2000_b1.mp4"
    faststart = root / "movies" / "faststart.mp4"
    subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-v",
            "error",
            "-i",
            str(good),
            "-c",
            "copy",
            "-movflags",
            "+faststart",
            str(faststart),
        ],
        check=True,
    )
    data = faststart.read_bytes()
    (root / "movies" / "truncated.mp4").write_bytes(data[: int(len(data) * 0.55)])
    faststart.unlink()
    (root / "movies" / "junk.mp4").write_bytes(np.random.default_rng(3).bytes(20000))
    rows = [
        "E_2000_b1\tE\t1\t2000\tmovies/E_2000_b1.mp4\tpressure/E_2000_b1.txt",
        "VE_2000_b1\tVE\t1\t2000\tmovies/VE_2000_b1.mp4\t",
        "cut\tE\t2\t2000\tmovies/truncated.mp4\tpressure/E_2000_b1.txt",
        "junk\tE\t3\t2000\tmovies/junk.mp4\tpressure/E_2000_b1.txt",
    ]
    header = "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"
    (root / "samples.tsv").write_text(
        header + "\n" + "\n".join(r + "\t240\t36" for r in rows) + "\n"
    )
    return root


def test_bad_files_fail_alone_with_reasons(tmp_path):
    lab = _lab_folder(tmp_path / "lab")
    work = tmp_path / "work"
    work.mkdir()
    run_snakemake(work, "--cores", "2", "--config", f"data_dir={lab}", check=True)
    samples = pd.read_csv(work / "results" / "samples.csv").set_index("sample")
    assert sorted(samples.index) == ["E_2000_b1", "VE_2000_b1", "cut", "junk"]
    assert samples.loc["E_2000_b1", "status"] in ("ok", "flagged")
    assert np.isfinite(samples.loc["E_2000_b1", "pc_kpa"])
    video_only = samples.loc["VE_2000_b1"]
    assert video_only["status"] == "flagged" and "no pressure log" in video_only["reason"]
    assert np.isfinite(video_only["r0_mm"]), "video results lost for want of a log"
    cut = samples.loc["cut"]
    assert cut["status"] == "failed"
    assert "truncated.mp4" in cut["reason"] and "frame" in cut["reason"], cut["reason"]
    frames = pd.read_csv(work / "results" / "frames" / "cut.csv")
    assert len(frames) > 0, "frames decoded before the truncation were lost"
    junk = samples.loc["junk"]
    assert junk["status"] == "failed" and "junk.mp4" in junk["reason"], junk["reason"]
    qc = pd.read_csv(work / "results" / "qc.csv")
    assert {"VE_2000_b1", "cut", "junk"} <= set(qc["sample"])
