"""Tables 3/4 statistics, samples.csv assembly and the growth window."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from cavrheo import tables
from cavrheo.contract import SAMPLE_COLUMNS
from cavrheo.window import growth_window


def _samples() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    rows = []
    for gel, pc in (("E", 11.4), ("VE", 14.9)):
        for rate in (500, 8000):
            for batch in (1, 2, 3):
                rows.append(
                    {
                        "sample": f"{gel}_{rate}_b{batch}",
                        "gel": gel,
                        "batch": batch,
                        "rate_ul_min": rate,
                        "status": "ok",
                        "reason": "",
                        "pc_kpa": pc + rng.normal(0, 0.5),
                        "r0_mm": 1.0 + 0.1 * batch,
                    }
                )
    rows[0]["status"] = "failed"
    return pd.DataFrame(rows)


def test_group_table_mean_sd_n_and_welch_p():
    samples = _samples()
    table = tables.group_table(samples, ["pc_kpa", "r0_mm"]).set_index(["gel", "rate_ul_min"])
    used = samples[samples["status"] != "failed"]
    e500 = used[(used["gel"] == "E") & (used["rate_ul_min"] == 500)]["pc_kpa"]
    ve500 = used[(used["gel"] == "VE") & (used["rate_ul_min"] == 500)]["pc_kpa"]
    row = table.loc[("E", 500)]
    assert row["n"] == 2, "the failed sample must be left out"
    assert np.isclose(row["pc_kpa_mean"], e500.mean())
    assert np.isclose(row["pc_kpa_sd"], e500.std(ddof=1))
    expected_p = stats.ttest_ind(e500, ve500, equal_var=False).pvalue
    assert np.isclose(row["pc_kpa_p"], expected_p)
    assert np.isclose(table.loc[("VE", 500), "pc_kpa_p"], expected_p)
    assert table.loc[("VE", 8000), "pc_kpa_p"] < 0.01, "3.5 kPa apart with sd 0.5"


def test_samples_table_contract_order_and_merged_status():
    summaries = [{"sample": "a", "gel": "E", "status": "ok", "reason": "", "extra_x": 1.0}]
    mechanics = [{"status": "flagged", "reason": "mechanics: solver stopped", "model": "fe_1d"}]
    table = tables.samples_table(summaries, mechanics)
    assert list(table.columns[: len(SAMPLE_COLUMNS)]) == list(SAMPLE_COLUMNS)
    assert table.loc[0, "status"] == "flagged"
    assert table.loc[0, "reason"] == "mechanics: solver stopped"
    assert "extra_x" in table.columns
    assert list(tables.qc_table(table)["sample"]) == ["a"]


def test_markdown_shows_mean_sd_n():
    text = tables.to_markdown(
        tables.group_table(_samples(), ["pc_kpa"]), title="T3", quantities=["pc_kpa"]
    )
    assert text.startswith("### T3")
    assert "± " in text and "(3)" in text and "p pc_kpa" in text


def test_growth_window_stops_at_the_collapsing_frame():
    frame = np.arange(12)
    r = np.array([np.nan, np.nan, 1.0, 1.5, 1.9, 2.2, 2.4, 2.5, 1.2, np.nan, np.nan, np.nan])
    detected = np.isfinite(r).astype(int)
    window = growth_window(frame, r, detected, onset_frame=2, collapse_frame=9)
    assert window.ok and window.onset_frame == 2 and window.last_frame == 7
    assert window.collapse_time_frames == 7.5
    assert not growth_window(frame, r, detected, onset_frame=None, collapse_frame=None).ok
