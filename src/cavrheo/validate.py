"""Checks on the sample sheet and materials sheet that a JSON schema cannot express.

The workflow runs these before building its job graph, so a bad sheet stops the run
before any work. Every message names the file, the row (as the line number in the file,
the header being line 1) and the column, so that a person can go straight to the cell.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import pandas as pd

from cavrheo.rolling_shutter import parse_readout_ms
from cavrheo.transfer import check_transfer

SAMPLE_COLUMNS = ("sample", "gel", "batch", "rate_ul_min", "movie")
OPTIONAL_SAMPLE_COLUMNS = ("pressure", "fps", "um_per_px")
# Per-sample segmentation overrides (README "Per-sample overrides"): text cells, "" = auto.
SEGMENT_OVERRIDE_COLUMNS = ("onset_frame", "end_frame", "roi_px", "readout_ms", "transfer")
MATERIAL_COLUMNS = ("gel", "specimen", "test", "path")
SAMPLE_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
MOVIE_SUFFIXES = (".mov", ".mp4", ".avi", ".mkv", ".m4v")


class SheetError(ValueError):
    """A sample or materials sheet that the workflow cannot run on."""


def _line(index: int) -> int:
    """Line number in the file of data row ``index`` (header is line 1)."""
    return index + 2


_BOMS = (
    (b"\xef\xbb\xbf", "utf-8-sig"),
    (b"\xff\xfe", "utf-16"),
    (b"\xfe\xff", "utf-16"),
)
SAVE_AS = (
    'save it from the spreadsheet as tab-separated text ("Text (Tab delimited)" or "Unicode Text")'
)


def _decode(path: Path) -> str:
    """Text of a sheet: UTF-8 with or without BOM, or UTF-16 with BOM (Excel's
    "Unicode Text"); any other encoding is refused with the line and column of the first
    byte that is not UTF-8."""
    data = path.read_bytes()
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            try:
                return data.decode(encoding)
            except UnicodeDecodeError as err:
                raise SheetError(
                    f"{path}: not valid {encoding} text after its BOM: {err}"
                ) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise SheetError(
            f"{path}: line {line}, character {column}: byte 0x{data[err.start]:02x} is not "
            'UTF-8 text; save the sheet as Excel\'s "Unicode Text" or as tab-separated '
            "text in UTF-8"
        ) from None


def _separator_problem(path: Path, header: str) -> str | None:
    """A message when the header line is not tab-separated but comma/semicolon-separated."""
    if "\t" in header:
        return None
    for name, char in (("semicolons", ";"), ("commas", ",")):
        if header.count(char) >= 1:
            return (
                f"{path}: line 1 (the header) holds no tab but {header.count(char)} {name} "
                f"({header[:60]!r}): the sheet must be tab-separated; {SAVE_AS}"
            )
    return None


def read_sheet(path: str | Path) -> pd.DataFrame:
    """Read a tab-separated sheet with every cell as text (empty cells as "").

    Accepts what spreadsheets write: UTF-8 with or without a BOM, UTF-16 with a BOM
    (Excel's "Unicode Text"), CRLF or LF line ends, quoted cells, trailing blank lines
    and trailing blank columns (or cells).

    Parameters
    ----------
    path
        The ``samples.tsv`` or ``materials.tsv`` file.

    Returns
    -------
    pandas.DataFrame
        Columns as in the file, stripped of surrounding white space.

    Raises
    ------
    SheetError
        File missing, not UTF-8/UTF-16 text, not tab-separated (commas or semicolons in
        the header), a row with more filled cells than the header has columns, or a
        filled cell under an empty header; each message names the line and column.
    """
    path = Path(path)
    if not path.is_file():
        raise SheetError(f"{path}: file not found")
    text = _decode(path)
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise SheetError(f"{path}: empty sheet (no header row)")
    problem = _separator_problem(path, lines[0])
    if problem:
        raise SheetError(problem)
    rows = list(csv.reader(lines, delimiter="\t"))
    header = [cell.strip() for cell in rows[0]]
    while header and header[-1] == "":
        header.pop()
    problems = []
    body = []
    for number, row in enumerate(rows[1:], start=2):
        cells = [cell.strip() for cell in row]
        if not any(cells):
            continue  # a blank line, or one of empty cells only
        if len(header) > 1 and len(cells) == 1:
            for name, char in (("semicolons", ";"), ("commas", ",")):
                if char in cells[0]:
                    problems.append(
                        f"{path}: line {number}, column 1: no tab but "
                        f"{cells[0].count(char)} {name} ({cells[0][:60]!r}): rows must be "
                        f"tab-separated like the header; {SAVE_AS}"
                    )
                    break
        extra = [c for c in cells[len(header) :] if c]
        if extra:
            problems.append(
                f"{path}: line {number}, column {len(header) + 1}: {len(cells)} cells but the "
                f"header has {len(header)} columns (extra cell {extra[0]!r})"
            )
        cells = (cells + [""] * len(header))[: len(header)]
        for column, (name, cell) in enumerate(zip(header, cells, strict=True), start=1):
            if name == "" and cell:
                problems.append(
                    f"{path}: line {number}, column {column}: {cell!r} under an empty header"
                )
        body.append(cells)
    if problems:
        raise SheetError("\n".join(problems))
    keep = [i for i, name in enumerate(header) if name]
    table = pd.DataFrame(
        [[row[i] for i in keep] for row in body], columns=[header[i] for i in keep], dtype=str
    )
    table.attrs["lines"] = [
        number for number, row in enumerate(rows[1:], start=2) if any(c.strip() for c in row)
    ]
    return table


DECIMAL_COMMA = re.compile(r"^[-+]?\d*,\d+(?:[eE][-+]?\d+)?$")


def _number(value: str) -> float | None:
    if value == "":
        return None
    try:
        number = float(value)
    except ValueError:
        return math.nan
    return number


def _not_number(value: str, what: str) -> str:
    """Why ``value`` is refused, with the fix for a decimal comma."""
    if DECIMAL_COMMA.match(value):
        return (
            f"{value!r} has a decimal comma: write {value.replace(',', '.')!r} "
            "(numbers need a decimal point)"
        )
    return f"{value!r} is not {what}"


def check_sample_sheet(
    table: pd.DataFrame,
    *,
    path: str | Path,
    gels: Iterable[str],
    data_dir: str | Path,
    check_files: bool = True,
) -> pd.DataFrame:
    """Validate ``samples.tsv`` and return it with typed columns.

    Parameters
    ----------
    table
        The sheet as read by :func:`read_sheet` (all cells text).
    path
        The sheet's path, used in messages.
    gels
        Gel names configured under ``gels:``.
    data_dir
        Folder the ``movie`` and ``pressure`` paths are relative to.
    check_files
        Check that movie and pressure files exist (off for the demo, whose files a rule
        generates).

    Returns
    -------
    pandas.DataFrame
        ``sample``, ``gel``, ``batch`` as text; ``rate_ul_min``, ``fps``, ``um_per_px``
        as floats (NaN where empty); ``movie`` and ``pressure`` as given.

    Raises
    ------
    SheetError
        With one line per problem, each naming the row and column.
    """
    problems: list[str] = []
    missing = [c for c in SAMPLE_COLUMNS if c not in table.columns]
    if missing:
        raise SheetError(
            f"{path}: missing column(s) {', '.join(missing)} "
            f"(line 1 has: {', '.join(map(str, table.columns)) or 'nothing'})"
        )
    # Line numbers of the rows in the file (blank lines skipped). Popped: pandas deep-copies
    # attrs on every operation, which made each SAMPLES.loc lookup cost milliseconds.
    lines = table.attrs.pop("lines", None) or [_line(i) for i in range(len(table))]
    table = table.reset_index(drop=True).copy()
    for column in (*OPTIONAL_SAMPLE_COLUMNS, *SEGMENT_OVERRIDE_COLUMNS):
        if column not in table.columns:
            table[column] = ""
    gels = set(gels)
    data_dir = Path(data_dir)
    seen: dict[str, int] = {}
    for index, row in enumerate(table.to_dict("records")):
        where = f"{path}: row {lines[index]}"
        problems.extend(_id_problems(row["sample"], where, seen, lines[index]))
        problems.extend(_value_problems(row, where, gels))
        problems.extend(_override_problems(row, where))
        problems.extend(_file_problems(row, where, data_dir, check_files))
    if problems:
        raise SheetError("\n".join(problems))
    for column in ("rate_ul_min", "fps", "um_per_px"):
        table[column] = pd.to_numeric(table[column].replace("", math.nan))
    return table


def _id_problems(sample: str, where: str, seen: dict[str, int], line: int) -> list[str]:
    """A malformed or repeated sample id (``seen`` maps ids to their first row)."""
    if not SAMPLE_ID.match(sample):
        return [f"{where}, column sample: id {sample!r} must match [A-Za-z0-9_.-]+"]
    if sample in seen:
        return [
            f"{where}, column sample: duplicate sample id {sample!r} (first on row {seen[sample]})"
        ]
    seen[sample] = line
    return []


def _value_problems(row: dict, where: str, gels: set[str]) -> list[str]:
    """An unknown gel, a rate that is not positive, a bad fps, scale or clock offset."""
    problems = []
    if row["gel"] not in gels:
        problems.append(
            f"{where}, column gel: unknown gel {row['gel']!r} "
            f"(config gels: {', '.join(sorted(gels))})"
        )
    rate = _number(row["rate_ul_min"])
    if rate is None or not (rate > 0 and math.isfinite(rate)):
        why = _not_number(row["rate_ul_min"], "a positive number")
        problems.append(f"{where}, column rate_ul_min: {why}")
    for column in ("fps", "um_per_px"):
        value = _number(row[column])
        if value is not None and not (value > 0 and math.isfinite(value)):
            why = _not_number(row[column], "a positive number")
            problems.append(f"{where}, column {column}: {why}")
    offset = _number(row.get("clock_offset_s") or "")
    if offset is not None and not math.isfinite(offset):
        why = _not_number(row["clock_offset_s"], "a number")
        problems.append(f"{where}, column clock_offset_s: {why}")
    return problems


def _file_problems(row: dict, where: str, data_dir: Path, check_files: bool) -> list[str]:
    """An empty movie cell; with ``check_files``, a movie or log that is not there or a
    movie file of an unknown kind."""
    problems = []
    movie = row["movie"]
    if movie == "":
        problems.append(f"{where}, column movie: empty")
    elif check_files:
        movie_path = data_dir / movie
        if not movie_path.exists():
            problems.append(f"{where}, column movie: file not found: {movie_path}")
        elif movie_path.is_file() and movie_path.suffix.lower() not in MOVIE_SUFFIXES:
            problems.append(
                f"{where}, column movie: {movie_path} is not a movie "
                f"({', '.join(MOVIE_SUFFIXES)}) or a folder of frames"
            )
    if check_files and row["pressure"] != "":
        log_path = data_dir / row["pressure"]
        if not log_path.is_file():
            problems.append(f"{where}, column pressure: file not found: {log_path}")
    return problems


def _frame_number(value: str) -> int | None:
    """A frame index cell: None when empty; raises ValueError unless a whole number >= 1."""
    if value == "":
        return None
    number = float(value)
    if not (math.isfinite(number) and number == int(number) and number >= 1):
        raise ValueError(value)
    return int(number)


def _roi(value: str) -> list[int] | None:
    """An ``x0,y0,x1,y1`` cell (px, x1/y1 exclusive): None when empty; else ValueError."""
    if value == "":
        return None
    parts = [p.strip() for p in re.split(r"[,;\s]+", value.strip()) if p.strip()]
    if len(parts) != 4 or not all(re.fullmatch(r"[0-9]+", p) for p in parts):
        raise ValueError(value)
    x0, y0, x1, y1 = (int(p) for p in parts)
    if not (x1 - x0 >= 8 and y1 - y0 >= 8):
        raise ValueError(value)
    return [x0, y0, x1, y1]


def _override_problems(row: Mapping[str, str], where: str) -> list[str]:
    problems = []
    frames = {}
    for column in ("onset_frame", "end_frame"):
        try:
            frames[column] = _frame_number(row.get(column) or "")
        except ValueError:
            problems.append(f"{where}, column {column}: {row[column]!r} is not a frame number >= 1")
    if frames.get("onset_frame") and frames.get("end_frame"):
        if frames["end_frame"] <= frames["onset_frame"]:
            problems.append(
                f"{where}, column end_frame: {frames['end_frame']} is not after "
                f"onset_frame {frames['onset_frame']}"
            )
    try:
        _roi(row.get("roi_px") or "")
    except ValueError:
        problems.append(
            f"{where}, column roi_px: {row['roi_px']!r} is not x0,y0,x1,y1 "
            "(whole px, x0 + 8 <= x1, y0 + 8 <= y1)"
        )
    try:
        parse_readout_ms(row.get("readout_ms") or "")
    except ValueError:
        problems.append(
            f"{where}, column readout_ms: {row['readout_ms']!r} is not a rolling-shutter "
            "readout time in ms >= 0 (empty or auto: estimated from the movie)"
        )
    try:
        check_transfer(row.get("transfer") or "auto")
    except ValueError:
        problems.append(
            f"{where}, column transfer: {row['transfer']!r} is not a transfer curve (auto, "
            "linear, bt709, srgb, hlg or a gamma number, optionally :limited or :full)"
        )
    return problems


def segment_overrides(row: Mapping[str, str]) -> dict:
    """The per-sample segmentation overrides of a validated sample row.

    Returns
    -------
    dict
        ``onset_frame``, ``end_frame`` (int or None) and ``roi_px`` (list of 4 int or
        None), as :func:`cavrheo.segment.segment_movie` takes them; ``readout_ms`` (float,
        or ``"auto"``) only where that cell is filled (:mod:`cavrheo.rolling_shutter`);
        ``transfer`` (a curve or ``auto``, :mod:`cavrheo.transfer`) likewise.
    """
    out = {
        "onset_frame": _frame_number(str(row.get("onset_frame") or "")),
        "end_frame": _frame_number(str(row.get("end_frame") or "")),
        "roi_px": _roi(str(row.get("roi_px") or "")),
    }
    readout = str(row.get("readout_ms") or "").strip()
    if readout:
        ms = parse_readout_ms(readout)
        out["readout_ms"] = "auto" if ms is None else ms
    transfer = str(row.get("transfer") or "").strip()
    if transfer:
        out["transfer"] = check_transfer(transfer)
    return out


def check_materials_sheet(
    table: pd.DataFrame, *, path: str | Path, gels: Iterable[str], data_dir: str | Path
) -> pd.DataFrame:
    """Validate ``materials.tsv`` (columns gel, specimen, test, path).

    Raises
    ------
    SheetError
        Naming the row and column of every problem.
    """
    missing = [c for c in MATERIAL_COLUMNS if c not in table.columns]
    if missing:
        raise SheetError(
            f"{path}: missing column(s) {', '.join(missing)} "
            f"(line 1 has: {', '.join(map(str, table.columns)) or 'nothing'})"
        )
    gels = set(gels)
    problems = []
    # Line numbers of the rows in the file (blank lines skipped). Popped: pandas deep-copies
    # attrs on every operation, which made each SAMPLES.loc lookup cost milliseconds.
    lines = table.attrs.pop("lines", None) or [_line(i) for i in range(len(table))]
    for index, (_, row) in enumerate(table.iterrows()):
        where = f"{path}: row {lines[index]}"
        if row["gel"] not in gels:
            problems.append(f"{where}, column gel: unknown gel {row['gel']!r}")
        if row["test"] not in ("compression", "relaxation"):
            problems.append(
                f"{where}, column test: {row['test']!r} is neither compression nor relaxation"
            )
        if not (Path(data_dir) / row["path"]).is_file():
            problems.append(f"{where}, column path: file not found: {Path(data_dir) / row['path']}")
    if problems:
        raise SheetError("\n".join(problems))
    return table


def select_samples(table: pd.DataFrame, only: Iterable[str]) -> pd.DataFrame:
    """Keep the rows named in ``only`` (all rows when it is empty).

    Raises
    ------
    SheetError
        When ``only`` names a sample the sheet does not have (config key only_samples).
    """
    only = list(only)
    if not only:
        return table
    unknown = sorted(set(only) - set(table["sample"]))
    if unknown:
        raise SheetError(f"config key only_samples: unknown sample(s) {', '.join(unknown)}")
    return table[table["sample"].isin(only)]


def check_gel_config(gels: Mapping[str, Mapping]) -> None:
    """Cross-field checks on ``gels:`` that the schema cannot express.

    Raises
    ------
    SheetError
        Naming the config key, e.g. ``gels.E.prony``.
    """
    for name, gel in gels.items():
        prony = gel.get("prony")
        if prony and prony["g1"] + prony["g2"] >= 1:
            raise SheetError(f"config key gels.{name}.prony: g1 + g2 must be below 1")
        if prony and prony["tau1_min"] >= prony["tau2_min"]:
            raise SheetError(f"config key gels.{name}.prony: tau1_min must be below tau2_min")


def id_pattern(ids: Iterable[str]) -> str:
    """A regular expression matching exactly the given ids, built as a prefix tree.

    Used as the workflow's ``sample`` wildcard constraint: a pattern admitting any
    well-formed id lets ``results/qc/{sample}`` (a QC frames folder) claim
    ``results/qc/s1.mp4`` (a QC movie) for a sample ``s1.mp4`` that does not exist,
    and a flat alternation of 1000 ids is tried branch by branch against every path.
    The prefix tree is matched in time proportional to the path's length.
    """
    tree: dict = {}
    for sample in ids:
        node = tree
        for char in sample:
            node = node.setdefault(char, {})
        node[""] = {}

    def branch(node: dict) -> str:
        parts = [re.escape(char) + branch(child) for char, child in sorted(node.items()) if char]
        if not parts:
            return ""
        if "" in node:  # an id ends here, and longer ids continue
            return "(?:" + "|".join(parts) + ")?"
        return parts[0] if len(parts) == 1 else "(?:" + "|".join(parts) + ")"

    if not tree:
        return "(?!)"
    return branch(tree)
