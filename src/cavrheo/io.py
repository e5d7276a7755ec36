"""Atomic file writes, JSON side files and the stage logs.

Every result file is written to a temporary name in its own folder and moved into place
with :func:`os.replace`, so a run killed mid-write never leaves a half-written file that
a later run would take for a finished one. Combining the stages' statuses is
:mod:`cavrheo.status`; decoding what a side file holds is :mod:`cavrheo.sidecar`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

_UMASK = os.umask(0)
os.umask(_UMASK)


class AtomicFile:
    """A file written under a temporary name in its folder, moved into place on success.

    For results written bit by bit (a frames table streamed as a movie is read)::

        with AtomicFile(path) as handle:
            handle.write(...)

    On leaving the block normally the file is closed and renamed to ``path``; on an
    exception (or :meth:`abort`) the temporary file is removed and ``path`` untouched.
    An ``OSError`` (full disk, quota, file-size limit) names the file.
    """

    def __init__(self, path: str | Path, *, mode: str = "w", suffix: str = "") -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.", suffix=suffix or self.path.suffix, dir=self.path.parent
        )
        self.handle = os.fdopen(fd, mode)

    def commit(self) -> None:
        try:
            self.handle.close()
            # mkstemp creates the file 0600; results are meant to be read by the whole lab.
            os.chmod(self.tmp, 0o666 & ~_UMASK)
            os.replace(self.tmp, self.path)
        except OSError as err:
            self.abort()
            raise OSError(err.errno, f"cannot write {self.path}: {err.strerror or err}") from err

    def abort(self) -> None:
        try:
            self.handle.close()
        except OSError:
            pass
        Path(self.tmp).unlink(missing_ok=True)

    def __enter__(self):
        return self.handle

    def __exit__(self, kind, error, trace) -> None:
        if kind is None:
            self.commit()
            return
        self.abort()
        if isinstance(error, OSError) and not str(error).startswith("cannot write"):
            # A full disk, a quota or a file-size limit: name the file and leave nothing.
            raise OSError(
                error.errno, f"cannot write {self.path}: {error.strerror or error}"
            ) from error


def _atomic(path: str | Path, write, *, mode: str = "w", suffix: str = "") -> None:
    with AtomicFile(path, mode=mode, suffix=suffix) as handle:
        write(handle)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    _atomic(path, lambda handle: handle.write(text))


def write_csv(path: str | Path, table: pd.DataFrame) -> None:
    """Write a table as CSV atomically (no index; NaN as an empty cell)."""
    _atomic(path, lambda handle: table.to_csv(handle, index=False, lineterminator="\n"))


def _plain(value: Any) -> Any:
    """JSON-safe copy of a value: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, record: Mapping[str, Any]) -> None:
    """Write a record as indented JSON atomically (NaN becomes null)."""
    _atomic(path, lambda handle: json.dump(_plain(record), handle, indent=2, sort_keys=False))


def read_json(path: str | Path) -> dict[str, Any]:
    """Read a JSON record; null numbers come back as NaN-able None."""
    with open(path) as handle:
        return json.load(handle)


def write_manifest(path: str | Path, outputs: Mapping[str, str | Path]) -> None:
    """Write a job's manifest: each of its other output files with its SHA-256.

    A job that writes several files a sample (``dynamics``: pressure, clock, growth
    and mechanics files; ``summary``: summary, rheometry, balance and sphericity) writes
    its manifest last. A reader that needs several of them declares the manifest as
    its one input from that job and finds the files with :func:`manifest_paths`, so a
    1000-sample dry run resolves one file a job and sample instead of up to six.
    The manifest changes exactly when one of the files does: Snakemake re-runs a reader
    whose input is newer *and* differs in checksum, so a producer re-run that rewrites
    a sibling differently re-runs every reader, and one that changes nothing re-runs
    none (a sibling declared alone could be rewritten byte-identical while another
    sibling changed, and the reader would be skipped).
    """
    import hashlib

    entries = {}
    for name, file in outputs.items():
        digest = hashlib.sha256(Path(file).read_bytes()).hexdigest()
        entries[name] = {"path": str(file), "sha256": digest}
    write_json(path, {"outputs": entries})


def manifest_paths(path: str | Path) -> dict[str, Path]:
    """The output files a manifest (:func:`write_manifest`) lists, by name."""
    return {name: Path(entry["path"]) for name, entry in read_json(path)["outputs"].items()}


def figure_bytes(fig, *, fmt: str = "png", dpi: int = 110) -> bytes:
    """A matplotlib figure rendered to bytes, without timestamp metadata (deterministic).

    Rendering is where matplotlib raises on data it cannot draw (e.g. a log axis with
    nothing positive), so a caller can tell a drawing failure from a write failure.
    """
    import io

    metadata = {"Software": None} if fmt == "png" else {"CreationDate": None}
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi, metadata=metadata)
    return buffer.getvalue()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    _atomic(path, lambda handle: handle.write(data), mode="wb")


def save_figure(fig, path: str | Path, *, dpi: int = 110) -> None:
    """Save a matplotlib figure atomically with no timestamp metadata (deterministic)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    write_bytes(path, figure_bytes(fig, fmt=fmt, dpi=dpi))


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an image as PNG atomically (OpenCV channel order: BGR or gray).

    ``cv2.imwrite`` returns False on a failed write and may leave a partial file; this
    raises instead (naming the file) and leaves nothing.
    """
    import cv2

    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise ValueError(f"cannot encode {path} as PNG (image {image.shape} {image.dtype})")
    write_bytes(path, encoded.tobytes())


def number(value: Any) -> float:
    """A float from a JSON value (None becomes NaN)."""
    if value is None:
        return math.nan
    return float(value)


def open_log(path: str | Path, name: str):
    """A logger writing to one stage's log file (and nothing else)."""
    import logging

    logger = logging.getLogger(f"cavrheo.{name}")
    logger.setLevel(logging.INFO)
    logger.handlers.clear()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, mode="w")
    handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    logger.addHandler(handler)
    logger.propagate = False
    return logger


@contextmanager
def timed_stage(log, stage: str) -> Iterator[None]:
    """Log one stage's wall and CPU time and the process's peak RSS when it ends.

    What a rule's ``benchmark:`` file held, kept in the job's log: the result files stay
    byte-identical, and a dry run does not pay that directive's cost for every job.
    """
    import resource
    import time

    wall, cpu = time.perf_counter(), time.process_time()
    try:
        yield
    finally:
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        log.info(
            "%s: wall %.3f s, CPU %.3f s, peak RSS %.0f MB",
            stage,
            time.perf_counter() - wall,
            time.process_time() - cpu,
            peak_mb,
        )
