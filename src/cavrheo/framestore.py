"""Per-frame rows and outlines of a movie, kept in memory only while they can change.

A 10-minute 240 fps movie has 144,000 frames. One dict per frame row (about 0.9 kB) and
one outline array per frame (a few kB) grow with the movie; these stores keep only the
frames that the segmentation's state machine may still rewrite (a collapse decided a few
frames late rewrites the rows from it on) and pass the settled ones on: to a file being
written (an :class:`cavrheo.io.AtomicFile`, renamed into place when the movie ends, so a
killed run leaves no partial table), or, without a file, into compact typed tables.

Both stores index frames from 0 in the order they were appended.
"""

from __future__ import annotations

import shutil
import zipfile
from array import array
from collections import deque
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.io import AtomicFile

CHUNK_ROWS = 2048  # settled rows turned into a typed table (or CSV text) at a time


class FrameRows:
    """Rows (dicts) appended frame by frame; rows settled by :meth:`settle` leave memory.

    Parameters
    ----------
    columns : sequence of str
        Column order of the table.
    int_columns : sequence of str
        Columns stored as integers.
    csv_path : path, optional
        Stream the table there (CSV: no index, NaN as an empty cell, "\\n" line ends,
        the bytes :func:`cavrheo.io.write_csv` writes for the whole table). Written under a
        temporary name and moved into place by :meth:`finish`; :meth:`abort` removes it.
        Without a path the table is kept in memory as typed chunks.
    """

    def __init__(self, columns, *, int_columns=(), csv_path: str | Path | None = None) -> None:
        self.columns = list(columns)
        self.int_columns = [c for c in int_columns if c in self.columns]
        self._recent: deque[dict] = deque()
        self._first = 0  # frame index of self._recent[0]
        self._chunks: list[pd.DataFrame] = []
        self._file = AtomicFile(csv_path) if csv_path is not None else None
        self._header = True

    def __len__(self) -> int:
        return self._first + len(self._recent)

    def append(self, row: dict) -> None:
        self._recent.append(row)

    def _check(self, index: int) -> int:
        if not self._first <= index < len(self):
            raise IndexError(f"frame {index} is settled or not read (rows {self._first}..)")
        return index - self._first

    def __getitem__(self, index: int) -> dict:
        return self._recent[self._check(index)]

    def __setitem__(self, index: int, row: dict) -> None:
        self._recent[self._check(index)] = row

    def _table(self, rows: list[dict]) -> pd.DataFrame:
        table = pd.DataFrame(rows, columns=self.columns)
        for column in self.int_columns:
            table[column] = table[column].astype(int)
        return table

    def _flush(self, n: int) -> None:
        rows = [self._recent.popleft() for _ in range(n)]
        self._first += n
        table = self._table(rows)
        if self._file is None:
            self._chunks.append(table)
        else:
            table.to_csv(self._file.handle, index=False, header=self._header, lineterminator="\n")
            self._header = False

    def settle(self, before: int) -> None:
        """Rows of frames before ``before`` will not change: pass them on in chunks."""
        while min(before, len(self)) - self._first >= CHUNK_ROWS:
            self._flush(CHUNK_ROWS)

    def retime(self, column: str, values: np.ndarray) -> None:
        """Replace ``column`` of every row (``values[i]`` for frame i), settled ones too: a
        streamed file is rewritten (its other cells kept as text) before :meth:`finish`."""
        for i, row in enumerate(self._recent, start=self._first):
            row[column] = float(values[i])
        start = 0
        for table in self._chunks:
            table[column] = values[start : start + len(table)]
            start += len(table)
        if self._file is None or self._header:
            return
        self._file.handle.close()
        old, self._file = self._file, AtomicFile(self._file.path)
        try:
            reader = pd.read_csv(old.tmp, dtype=str, keep_default_na=False, chunksize=CHUNK_ROWS)
            for chunk in reader:
                chunk[column] = values[start : start + len(chunk)]
                start += len(chunk)
                chunk.to_csv(self._file.handle, index=False, header=start <= len(chunk),
                             lineterminator="\n")  # fmt: skip
        finally:
            old.abort()

    def finish(self) -> pd.DataFrame | None:
        """Settle every row. The whole table (in memory), or None once the file is in place."""
        if self._recent or (self._header and self._file is not None):
            self._flush(len(self._recent))
        if self._file is not None:
            self._file.commit()
            return None
        if not self._chunks:
            return self._table([])
        table = pd.concat(self._chunks, ignore_index=True)
        self._chunks = [table]
        return table

    def abort(self) -> None:
        """Remove the file being written (an error before :meth:`finish`)."""
        if self._file is not None:
            self._file.abort()


class FrameOutlines:
    """Outline points (N, 2) float32 per frame; outlines settled by :meth:`settle` leave memory.

    Without a ``folder`` the settled outlines stay as a list of ``(frame, points)``; with
    one they are appended to two temporary files there (x and y, float32) and
    :meth:`write_npz` streams them into the ``.npz`` of :func:`cavrheo.segment.write_outlines`.
    """

    def __init__(self, folder: str | Path | None = None) -> None:
        self._recent: deque[tuple[int, np.ndarray]] = deque()
        self._kept: list[tuple[int, np.ndarray]] = []
        self._index = array("q")
        self._count = array("q")
        self._xy = None
        if folder is not None:
            folder = Path(folder)
            self._xy = [AtomicFile(folder / f".outlines_{a}.tmp", mode="wb") for a in "xy"]

    def append(self, item: tuple[int, np.ndarray]) -> None:
        """Add ``(frame, points)``; frames in increasing order."""
        index, points_xy = item
        self._recent.append((index, np.asarray(points_xy, dtype="<f4")))

    def drop_from(self, index: int) -> None:
        """Forget the outlines of frames from ``index`` on (they must not be settled)."""
        while self._recent and self._recent[-1][0] >= index:
            self._recent.pop()

    def settle(self, before: int) -> None:
        while self._recent and self._recent[0][0] < before:
            index, points = self._recent.popleft()
            if self._xy is None:
                self._kept.append((index, points))
                continue
            self._index.append(index)
            self._count.append(len(points))
            for axis, temp in enumerate(self._xy):
                temp.handle.write(np.ascontiguousarray(points[:, axis]).tobytes())

    def as_list(self) -> list[tuple[int, np.ndarray]]:
        """All outlines as ``(frame, points)`` (in-memory store only)."""
        if self._xy is not None:
            raise ValueError("outlines were streamed to disk: use write_npz")
        return [*self._kept, *self._recent]

    def write_npz(self, path: str | Path) -> None:
        """Write every outline to ``path`` (atomically) and drop the temporary files."""
        self.settle(np.iinfo(np.int64).max)
        if self._xy is None:
            from cavrheo.segment import write_outlines

            write_outlines(path, self.as_list())
            return
        for temp in self._xy:
            temp.handle.flush()
        counts = np.array(self._count, dtype=np.int64)
        arrays = {
            "frame_index": np.array(self._index, dtype=np.int64),
            "offsets": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        }
        n_points = int(arrays["offsets"][-1])
        try:
            with AtomicFile(path, mode="wb", suffix=".npz") as handle:
                with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                    for name, values in arrays.items():
                        with zf.open(f"{name}.npy", "w", force_zip64=True) as entry:
                            np.lib.format.write_array(entry, values)
                    for name, temp in zip(("x_px", "y_px"), self._xy, strict=True):
                        with zf.open(f"{name}.npy", "w", force_zip64=True) as entry:
                            header = {"descr": "<f4", "fortran_order": False, "shape": (n_points,)}
                            np.lib.format.write_array_header_1_0(entry, header)
                            with open(temp.tmp, "rb") as source:
                                shutil.copyfileobj(source, entry, 1 << 20)
        finally:
            self.abort()

    def abort(self) -> None:
        """Remove the temporary files."""
        for temp in self._xy or ():
            temp.abort()
