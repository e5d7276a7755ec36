"""The small lab shared by the CLI tests: two good demo samples and bad inputs made from them.

Two good demo samples (320x180 px, short movies) are the sources; each fault is derived
from one of them, chosen by a seeded draw. Movies: truncated, zero bytes, garbage bytes
under a video extension (.mov and .mp4), 2 frames, 1x1 px; and three inputs a scientist
expects to be *measured*, not failed: a 16-bit TIFF folder, a folder mixing colour and
grey frames (both hold exactly the source's pixels), and a phone movie with a 90-degree
display-matrix rotation. Pressure logs: only a header, binary garbage, volts where counts
are configured, a log whose pressure never rises, and no log at all. To keep the batch
short (every sample costs four jobs), the three movies that must be measured carry three
of the bad logs: such a sample's one reason is its log's. One more row is a good sample
behind awkward paths: its movie and log are symlinks in folders named with spaces and
non-ASCII letters.

Built once per test session (``conftest.fault_lab``): test_faults runs every row of the
sheet and compares with one clean run of the good samples alone (``conftest.good_run``).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from cavrheo.synth import demo_sample_table, write_sample
from cavrheo.video import iter_frames

FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
GOOD = ("E_8000_b1", "E_8000_b2")
HEADER = "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"
# fault -> (file under faults/, expected status, words the reason must hold)
MOVIE_FAULTS = {
    "truncated": ("truncated.mp4", "failed", "truncated"),
    "zero_bytes": ("zero.mp4", "failed", "empty file"),
    "garbage": ("garbage.mov", "failed", "cannot open"),
    "junk_mp4": ("junk.mp4", "failed", "cannot open"),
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
# A good movie whose sheet row leaves the pressure cell empty: measured, flagged.
NO_LOG = "no_log"
# A good movie and its log in folders named with spaces and non-ASCII letters, each file
# a symlink to the source's (the run reaches the lab and its working directory through
# such names too): measured exactly as its source, byte for byte.
PATHS = "paths"
PATHS_MOVIE, PATHS_LOG = "Filme é ñ/Blase 1 ß.mp4", "Drück Logs/log 1 µ.txt"
FAST = "mechanics:\n  level: closed_form\n"


def _ffmpeg(*args) -> None:
    subprocess.run([FFMPEG, "-v", "error", "-y", *map(str, args)], check=True)


def _movie_faults(folder: Path, movie: Path) -> None:
    fast = folder / "fast.mp4"
    _ffmpeg("-i", movie, "-c", "copy", "-movflags", "+faststart", fast)
    data = fast.read_bytes()
    fast.unlink()
    # moov atom first: the cut movie opens cleanly and reports its full frame count.
    (folder / "truncated.mp4").write_bytes(data[: int(len(data) * 0.55)])
    (folder / "zero.mp4").write_bytes(b"")
    (folder / "garbage.mov").write_bytes(np.random.default_rng(3).bytes(30000))
    (folder / "junk.mp4").write_bytes(np.random.default_rng(5).bytes(20000))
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


def build_fault_lab(root: Path) -> dict[str, str]:
    """Write the lab folder under ``root / "lab"`` and ``root / "fast.yaml"`` (closed-form
    mechanics); return fault -> the good sample it was derived from."""
    lab = root / "lab"
    table = demo_sample_table(gels=("E",), rates_ul_min=(8000,), batches=(1, 2), width_px=320)
    rows = {row["sample"]: row for row in table.to_dict("records")}
    rng = np.random.default_rng(20261216)
    faults = [*MOVIE_FAULTS, *LOG_FAULTS, NO_LOG]
    source = dict(zip(faults, (str(s) for s in rng.choice(GOOD, size=len(faults))), strict=True))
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
    for name, column in ((PATHS_MOVIE, "movie"), (PATHS_LOG, "pressure")):
        (lab / name).parent.mkdir()
        (lab / name).symlink_to(lab / rows[GOOD[0]][column])
    line(PATHS, GOOD[0], PATHS_MOVIE, PATHS_LOG)
    for fault, base in source.items():
        folder = f"faults/{base}"
        if fault == NO_LOG:
            line(fault, base, rows[base]["movie"], "")
        elif fault in LOG_FAULTS:
            movie = f"{folder}/{GOOD_MOVIES[PAIRED[fault]]}" if fault in PAIRED else None
            log = f"{folder}/{LOG_FAULTS[fault][0]}"
            line(fault, base, movie or rows[base]["movie"], log)
        else:
            line(fault, base, f"{folder}/{MOVIE_FAULTS[fault][0]}", rows[base]["pressure"])
    (lab / "samples.tsv").write_text("\n".join(lines) + "\n")
    (root / "fast.yaml").write_text(FAST)
    return source
