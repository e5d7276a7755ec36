"""A bad config or sample sheet stops the run before any job, naming the key/row/column.

Each case edits one cell of a valid lab folder. The sheet's cells are checked on the
validation the workflow calls (``conftest.check_sheet``: fast); one bad sheet, every bad
config and the cross-field checks go through the CLI, which must fail with the message
and write no result file.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import check_sheet, run_snakemake

from cavrheo.validate import SheetError


def _edit_sheet(folder: Path, old: str, new: str) -> None:
    sheet = folder / "samples.tsv"
    text = sheet.read_text()
    assert old in text, f"test setup: {old!r} not in the sheet"
    sheet.write_text(text.replace(old, new, 1))


def test_valid_lab_folder_plans_every_stage(lab_folder, tmp_path):
    result = run_snakemake(tmp_path, "-n", "--cores", "1", "--config", f"data_dir={lab_folder}")
    assert result.returncode == 0, result.stderr[-3000:]
    for rule in ("segment", "dynamics", "summary", "qc_movie", "tables"):
        assert rule in result.stdout, f"rule {rule} missing from the plan"


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("a1\tE\t", "a1\tXX\t", "row 2, column gel: unknown gel 'XX'"),
        ("b1\tVE", "a1\tVE", "row 3, column sample: duplicate sample id 'a1'"),
        ("\t500\t", "\t-5\t", "row 2, column rate_ul_min: '-5' is not a positive number"),
        ("\t1000\t", "\t0\t", "row 3, column rate_ul_min: '0' is not a positive number"),
        ("movies/b1.mp4", "movies/missing.mp4", "row 3, column movie: file not found"),
        ("\t240\t36\n", "\t240\tabc\n", "row 2, column um_per_px: 'abc' is not a positive number"),
        ("\t240\t36\n", "\t240\t-1\n", "row 2, column um_per_px: '-1' is not a positive number"),
        (
            "sample\tgel\tbatch\trate_ul_min",
            "sample\tgel\tbatch\trate",
            "missing column(s) rate_ul_min",
        ),
        ("logs/a1.txt", "logs/nolog.txt", "row 2, column pressure: file not found"),
    ],
)
def test_bad_sheet_cell_is_named(lab_folder, old, new, expected):
    _edit_sheet(lab_folder, old, new)
    with pytest.raises(SheetError) as err:
        check_sheet(lab_folder)
    assert expected in str(err.value)


def test_bad_sheet_stops_before_any_job(lab_folder, tmp_path):
    _edit_sheet(lab_folder, "movies/b1.mp4", "movies/missing.mp4")
    result = run_snakemake(tmp_path, "--cores", "1", "--config", f"data_dir={lab_folder}")
    expected = "row 3, column movie: file not found"
    assert result.returncode != 0
    assert expected in result.stderr, result.stderr[-3000:]
    assert not (tmp_path / "results").exists(), "a job ran despite the invalid sheet"


@pytest.mark.parametrize(
    ("config", "expected"),
    [
        ("colour=blue", "'colour' was unexpected"),
        ("camera={'fps': -1, 'um_per_px': 36}", "-1"),
        ("mechanics={'level': 'magic'}", "'magic' is not one of"),
        ("only_samples=['zz9']", "only_samples: unknown sample(s) zz9"),
    ],
)
def test_bad_config_stops_before_any_job(lab_folder, tmp_path, config, expected):
    result = run_snakemake(tmp_path, "--cores", "1", "--config", f"data_dir={lab_folder}", config)
    assert result.returncode != 0
    assert expected in result.stderr, result.stderr[-3000:]
    assert not (tmp_path / "results").exists()


def test_inconsistent_prony_names_the_key(lab_folder, tmp_path):
    extra = tmp_path / "batch.yaml"
    extra.write_text(
        "gels:\n"
        "  E: {youngs_modulus_kpa: 12.58, c10_kpa: 2.1, viscosity_pa_s: 6,\n"
        "      prony: {g1: 0.6, g2: 0.5, tau1_min: 9.8, tau2_min: 133.1}}\n"
        "  VE: {youngs_modulus_kpa: 13.09, c10_kpa: 2.0, viscosity_pa_s: 9}\n"
    )
    result = run_snakemake(
        tmp_path, "--cores", "1", "--config", f"data_dir={lab_folder}", extra_config=extra
    )
    assert result.returncode != 0
    assert "gels.E.prony: g1 + g2 must be below 1" in result.stderr, result.stderr[-3000:]


def test_bad_clock_offset_override_names_the_cell(lab_folder, tmp_path):
    sheet = lab_folder / "samples.tsv"
    lines = sheet.read_text().splitlines()
    lines[0] += "\tclock_offset_s"
    lines[1] += "\tabc"
    lines[2] += "\t1.25"
    sheet.write_text("\n".join(lines) + "\n")
    result = run_snakemake(tmp_path, "--cores", "1", "--config", f"data_dir={lab_folder}")
    assert result.returncode != 0
    assert "row 2, column clock_offset_s: 'abc' is not a number" in result.stderr
    assert "row 3" not in result.stderr, "a valid override was refused"
