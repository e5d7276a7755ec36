"""Shared helpers: drive the workflow through its CLI, as a user would."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def snakemake_command(
    workdir: Path, *args: str, extra_config: Path | None = None, profile: bool = False
) -> list[str]:
    """The ``snakemake`` command line for the project's Snakefile in ``workdir``.

    ``extra_config`` is a YAML file layered over ``config/config.yaml``; ``profile``
    keeps the workflow's default profile (``profiles/default``), off otherwise.
    """
    configs = [str(ROOT / "config" / "config.yaml")]
    if extra_config is not None:
        configs.append(str(extra_config))
    return [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(ROOT / "Snakefile"),
        "--configfile",
        *configs,
        "--directory",
        str(workdir),
        *([] if profile else ["--workflow-profile", "none"]),
        *args,
    ]


def run_snakemake(
    workdir: Path, *args: str, check: bool = False, extra_config: Path | None = None
) -> subprocess.CompletedProcess:
    """Run ``snakemake`` in ``workdir`` without the default profile."""
    command = snakemake_command(workdir, *args, extra_config=extra_config)
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    if check and result.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed ({result.returncode}):\n"
            f"{result.stdout[-4000:]}\n{result.stderr[-8000:]}"
        )
    return result


@pytest.fixture
def lab_folder(tmp_path: Path) -> Path:
    """A minimal lab folder: two samples with placeholder movie and log files."""
    data = tmp_path / "lab"
    (data / "movies").mkdir(parents=True)
    (data / "logs").mkdir()
    for name in ("a1", "b1"):
        (data / "movies" / f"{name}.mp4").write_bytes(b"")
        (data / "logs" / f"{name}.txt").write_text("millis,counts\n")
    (data / "samples.tsv").write_text(
        "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px\n"
        "a1\tE\t1\t500\tmovies/a1.mp4\tlogs/a1.txt\t240\t36\n"
        "b1\tVE\t1\t1000\tmovies/b1.mp4\t\t\t\n"
    )
    return data


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst
