"""The verification table of the mechanics hierarchy: every check passes its closed form."""

from __future__ import annotations

import pandas as pd
import pytest

from cavrheo import reference
from cavrheo.verification import CHECKS, Setup, table_s1_compression, verification_table


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    return verification_table(quick=True)


def test_verification_table_quick_passes(table):
    assert list(table.columns[:6]) == ["check", "expected", "got", "rel_error", "model", "cpu_s"]
    assert set(table["model"]) == {"closed_form", "fe_1d", "fe_axisym"}
    studies = table["check"].str.startswith("mesh_study")
    # Every closed-form comparison within 0.5 % (the brief's accuracy target); the
    # Table 1 row compares 6 x mean(C10) with the paper's rounded 12.58 kPa.
    assert (table.loc[~studies, "rel_error"] < 0.005).all(), table.loc[~studies]
    for prefix in ("mesh_study_fe_axisym", "mesh_study_fe_1d"):
        errs = table.loc[table["check"].str.startswith(prefix), "rel_error"].to_numpy()
        assert errs[-1] < 0.005 and errs[-1] < errs[0], errs  # converges on refinement
    # cpu_s is recorded for the speed chart; speed goals live in benchmarks, not tests.
    assert (table["cpu_s"] >= 0).all()


def test_every_registered_check_has_rows_with_unique_names(table):
    assert table["check"].is_unique
    assert len(CHECKS) >= 10 and all(callable(fn) for fn in CHECKS)


def test_one_check_alone_reads_the_paper_numbers():
    """Table S1: 78 % compression of C10 = 2.095 kPa gives -85.648 kPa (tension positive)."""
    (row,) = table_s1_compression(Setup())
    assert row["expected"] == pytest.approx(reference.TABLE_S1_COMPRESSION["stress_kpa"] * 1e3)
    assert row["rel_error"] < 1e-4  # the printed value has five digits
