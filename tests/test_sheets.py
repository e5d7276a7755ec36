"""Sample sheets as labs save them: on the validation the workflow calls, and through the CLI.

Accepted: UTF-8 with or without a BOM, UTF-16 with a BOM (Excel "Unicode Text"), CRLF
line ends, trailing blank lines and trailing blank columns; the dry run then plans every
sample. Refused before any job, with a message naming what was found and where: a comma-
or semicolon-separated sheet, decimal commas, a cell past the last column, a non-UTF-8
file. No results/ folder is created on a refused sheet.
"""

from __future__ import annotations

import pytest
from conftest import check_sheet, run_snakemake

from cavrheo import validate

HEADER = ["sample", "gel", "batch", "rate_ul_min", "movie", "pressure", "fps", "um_per_px"]
ROWS = [
    ["a1", "E", "1", "500", "movies/a1.mp4", "logs/a1.txt", "240", "36"],
    ["b1", "VE", "1", "1000", "movies/b1.mp4", "", "", ""],
]


def _text(sep="\t", rows=ROWS, header=HEADER, newline="\n", tail=""):
    lines = [sep.join(header)] + [sep.join(row) for row in rows]
    return newline.join(lines) + newline + tail


def _plan(lab, tmp_path):
    return run_snakemake(tmp_path, "-n", "--cores", "1", "--config", f"data_dir={lab}")


UTF16_CRLF = _text(newline="\r\n").encode("utf-16")  # Excel "Unicode Text"
BLANKS = _text(
    header=[*HEADER, "", ""],
    rows=[[*r, "", ""] for r in ROWS],
    newline="\r\n",
    tail="\r\n\r\n\t\t\t\r\n",
).encode("utf-8-sig")
ACCEPTED = {
    "utf8": _text().encode("utf-8"),
    "utf8_bom": b"\xef\xbb\xbf" + _text().encode("utf-8"),
    "utf16_bom_crlf": UTF16_CRLF,
    "utf16_be_bom": b"\xfe\xff" + _text().encode("utf-16-be"),
    "crlf_blank_lines_and_columns_bom": BLANKS,
    "quoted_cells": _text().replace("movies/a1.mp4", '"movies/a1.mp4"').encode(),
}


@pytest.mark.parametrize("name", list(ACCEPTED))
def test_sheets_as_spreadsheets_save_them_read_the_same(lab_folder, name):
    (lab_folder / "samples.tsv").write_bytes(ACCEPTED["utf8"])
    reference = check_sheet(lab_folder)
    (lab_folder / "samples.tsv").write_bytes(ACCEPTED[name])
    table = check_sheet(lab_folder)
    assert list(table.columns) == list(reference.columns)
    assert table.fillna(-1).equals(reference.fillna(-1)), table


def test_excel_sheet_plans_every_sample_through_the_cli(lab_folder, tmp_path):
    """UTF-16 with a BOM and CRLF (Excel "Unicode Text"): the other accepted forms are
    checked above on the function the workflow calls; one CLI run shows the wiring."""
    (lab_folder / "samples.tsv").write_bytes(UTF16_CRLF)
    result = _plan(lab_folder, tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    for sample in ("a1", "b1"):
        assert f"sample={sample}" in result.stdout, f"{sample} not planned"


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (_text(sep=";"), "line 1 (the header) holds no tab but 7 semicolons"),
        (
            _text(rows=[ROWS[0], [*ROWS[1][:6], "239,8", "36"]]),
            "row 3, column fps: '239,8' has a decimal comma: write '239.8'",
        ),
        (
            _text(rows=[[*ROWS[0][:3], "500,5", *ROWS[0][4:]], ROWS[1]]),
            "row 2, column rate_ul_min: '500,5' has a decimal comma: write '500.5'",
        ),
        (
            _text(rows=[ROWS[0], ["b1", "VE", "1", "1000", "movies/b1.mp4", "", "", "0,036"]]),
            "row 3, column um_per_px: '0,036' has a decimal comma",
        ),
        (
            _text(rows=[ROWS[0], [*ROWS[1], "stray"]]),
            "line 3, column 9: 9 cells but the header has 8 columns (extra cell 'stray')",
        ),
        (
            _text().replace("b1\tVE\t1\t1000\tmovies/b1.mp4\t\t\t", "b1,VE,1,1000,movies/b1.mp4"),
            "line 3, column 1: no tab but 4 commas",
        ),
        ("", "empty sheet (no header row)"),
        (
            _text(rows=[ROWS[0], ["", *ROWS[1][1:]]]).replace("VE\t1", "VE\t1", 1),
            "row 3, column sample",
        ),
    ],
)
def test_misformatted_sheets_are_named(lab_folder, data, expected):
    (lab_folder / "samples.tsv").write_text(data)
    with pytest.raises(validate.SheetError) as err:
        check_sheet(lab_folder)
    assert expected in str(err.value)


def test_latin1_sheet_names_the_line_and_byte(lab_folder):
    rows = [ROWS[0], ["b1", "VE", "Müller", *ROWS[1][3:]]]
    (lab_folder / "samples.tsv").write_bytes(_text(rows=rows).encode("latin-1"))
    with pytest.raises(validate.SheetError, match="line 3, character 8: byte 0xfc is not UTF-8"):
        check_sheet(lab_folder)


def test_misformatted_sheet_stops_the_cli_before_any_job(lab_folder, tmp_path):
    """One refused sheet through the CLI (each refusal's message is checked above)."""
    data, expected = _text(sep=","), "line 1 (the header) holds no tab but 7 commas"
    (lab_folder / "samples.tsv").write_text(data)
    result = run_snakemake(tmp_path, "--cores", "1", "--config", f"data_dir={lab_folder}")
    assert result.returncode != 0
    assert expected in result.stderr, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "results").exists(), "a job ran despite the invalid sheet"
