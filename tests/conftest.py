"""Shared helpers: drive the workflow through its CLI, as a user would.

The full-workflow runs are the suite's cost (each run pays every job's interpreter start
and the across-sample jobs), so the runs several files assert on are session fixtures here,
built once per session even across pytest-xdist workers (``build_once``): ``demo_run``
(three demo samples: test_workflow, tests/cluster) and ``fault_lab`` / ``good_run`` (the
small lab with its bad inputs and a clean run of its good samples: test_faults). New
tests should assert on these runs instead of starting their own.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Test files in the order they are handed to the xdist workers (--dist loadfile,
# --no-loadscope-reorder): the longest first, so that neither worker is left with a long
# file at the end; every other file follows in collection order.
LONGEST_FIRST = (
    "test_faults.py",
    "test_workflow.py",
    "test_interrupt.py",
    "test_validation.py",
    "test_segment_overrides.py",
    "test_properties.py",
    "test_sheets.py",
    "test_verification.py",
)


def pytest_collection_modifyitems(config, items):
    """Longest files first (stable: the order inside a file is kept)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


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


def check_sheet(lab: Path):
    """The lab's samples.tsv as the workflow's validation sees it (workflow/rules/
    common.smk calls the same functions), without the CLI: fast. Raises
    ``cavrheo.validate.SheetError`` with the message the CLI prints."""
    from cavrheo import validate

    sheet = validate.read_sheet(lab / "samples.tsv")
    return validate.check_sample_sheet(sheet, path="samples.tsv", gels=["E", "VE"], data_dir=lab)


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def build_once(tmp_path_factory, name: str, build: Callable[[Path], None]) -> Path:
    """The folder ``name``, filled by ``build(folder)`` once per test session.

    Under pytest-xdist every worker has its own session; they share the session's base
    folder (the parent of each worker's ``popen-gwN``), and a lock file there makes the
    first worker that asks build the folder while any other waits and then reuses it.
    A build that raises leaves no ``.done`` mark, so the next asker builds again (and
    reports the same failure).
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    folder, done = base / name, base / f"{name}.done"
    with open(base / f"{name}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            build(folder)
            done.touch()
    return folder


# The verification table (closed-form checks of the mechanics, ~40 s CPU) depends on no
# input: runs that test the plumbing (faults, paths, interrupts, restarts) leave it out
# with Snakemake's own flag; demo_run and test_verification keep it.
WITHOUT_VERIFICATION = ("--omit-from", "verification")

DEMO_SAMPLES = ["E_0500_b1", "E_4000_b2", "VE_8000_b3"]
DEMO_ONLY = "only_samples=[" + ",".join(DEMO_SAMPLES) + "]"


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> Path:
    """One full run of the workflow on three demo samples (default config, --cores 2)."""

    def build(workdir: Path) -> None:
        run_snakemake(workdir, "--cores", "2", "--config", DEMO_ONLY, check=True)

    return build_once(tmp_path_factory, "demo_run", build)


@dataclass(frozen=True)
class FaultLab:
    lab: Path  # the data folder: good samples, faults/, samples.tsv of every row
    fast: Path  # extra config: closed-form mechanics
    source: dict[str, str]  # fault -> the good sample it was made from


@pytest.fixture(scope="session")
def fault_lab(tmp_path_factory) -> FaultLab:
    """The small lab of tests/faultlab.py (two good samples and every kind of bad input)."""
    from faultlab import build_fault_lab

    def build(root: Path) -> None:
        (root / "source.json").write_text(json.dumps(build_fault_lab(root)))

    root = build_once(tmp_path_factory, "fault_lab", build)
    source = json.loads((root / "source.json").read_text())
    return FaultLab(root / "lab", root / "fast.yaml", source)


@pytest.fixture(scope="session")
def good_run(fault_lab, tmp_path_factory) -> Path:
    """A clean run (--cores 2, closed-form mechanics) of the fault lab's good samples
    alone: the reference that the per-sample outputs of other runs must equal byte for
    byte."""
    from faultlab import GOOD

    def build(workdir: Path) -> None:
        run_snakemake(
            workdir, "--cores", "2", *WITHOUT_VERIFICATION, "--config",
            f"data_dir={fault_lab.lab}", f"only_samples={list(GOOD)}",
            extra_config=fault_lab.fast, check=True,
        )  # fmt: skip

    return build_once(tmp_path_factory, "good_run", build)


def growing_penny_movie(seed: int, angle_deg: float, n_growth: int):
    """A penny crack seen edge-on at AR 8 growing from a = 150 to 190 px at 640x360 under a
    19.4 px needle, after 10 background frames: the frames and the true R_eff (px) of the
    n_growth growth frames."""
    import numpy as np

    from cavrheo.synth.scene import (
        EllipseState,
        SceneStyle,
        outline_area_perimeter,
        penny_outline,
        render_frame,
    )

    style, tip = SceneStyle(needle_width_px=19.4), (320.0, 170.0)
    rng = np.random.default_rng(seed)
    frames = [render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
              for _ in range(10)]  # fmt: skip
    states = [EllipseState(321.4, 171.2, a, a / 8.0, angle_deg, shape=penny_outline(1.0))
              for a in np.linspace(150.0, 190.0, n_growth)]  # fmt: skip
    frames += [render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
               for e in states]  # fmt: skip
    truth = np.array([2 * np.divide(*outline_area_perimeter(e.a_px, e.b_px, e.shape))
                      for e in states])  # fmt: skip
    return frames, truth
