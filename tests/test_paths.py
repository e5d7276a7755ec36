"""Paths with spaces, non-ASCII names and symlinks, in the data folder and the working
directory, through the CLI.

The data folder is reached through a symlink and is named with spaces and accents; the
movie sits in a folder with spaces and non-ASCII letters and is itself a symlink to a
file elsewhere; the pressure log likewise; the working directory has spaces and a
non-ASCII name and is reached through a symlink. The run must measure the sample
exactly as it does from plain paths: same frames table, same Pc, byte for byte, as the
session's clean run of the same sample from the plain fault lab (conftest ``good_run``).
"""

from __future__ import annotations

import os

import pandas as pd
from conftest import WITHOUT_VERIFICATION, run_snakemake
from faultlab import HEADER


def test_spaces_non_ascii_and_symlinks_everywhere(tmp_path, fault_lab, good_run):
    plain, sample = fault_lab.lab, "E_8000_b1"
    real = tmp_path / "Labor Daten – Müller ü"
    (real / "Filme é ñ").mkdir(parents=True)
    (real / "Drück Logs").mkdir()
    os.symlink(plain / "movies" / f"{sample}.mp4", real / "Filme é ñ" / "Blase 1 ß.mp4")
    os.symlink(plain / "pressure" / f"{sample}.txt", real / "Drück Logs" / "log 1 µ.txt")
    rows = (plain / "samples.tsv").read_text().splitlines()
    row = next(line for line in rows if line.startswith(f"{sample}\t")).split("\t")
    assert row[4:6] == [f"movies/{sample}.mp4", f"pressure/{sample}.txt"], row
    row[4], row[5] = "Filme é ñ/Blase 1 ß.mp4", "Drück Logs/log 1 µ.txt"
    (real / "samples.tsv").write_text(HEADER + "\n" + "\t".join(row) + "\n")
    data_link = tmp_path / "lab link"
    os.symlink(real, data_link)
    work_real = tmp_path / "Arbeits Ordner ø"
    work_real.mkdir()
    work_link = tmp_path / "work link"
    os.symlink(work_real, work_link)

    result = run_snakemake(
        work_link, "--cores", "2", *WITHOUT_VERIFICATION, "--config", f"data_dir={data_link}",
        extra_config=fault_lab.fast,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-4000:]

    samples = pd.read_csv(work_real / "results" / "samples.csv")
    assert list(samples["status"]) == ["ok"], samples["reason"].tolist()
    expected = pd.read_csv(good_run / "results" / "samples.csv").set_index("sample")
    for column in ("pc_kpa", "r0_mm", "r1_mm", "tau_ms", "t_init_s"):
        assert samples.loc[0, column] == expected.loc[sample, column], column
    for name in (f"frames/{sample}.csv", f"pressure/{sample}.csv", f"mechanics/{sample}.csv"):
        mine = (work_real / "results" / name).read_bytes()
        assert mine == (good_run / "results" / name).read_bytes(), name
    assert (work_real / "results" / "figures" / "qc_montage.png").stat().st_size > 0
