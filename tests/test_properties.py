"""No sample's values can break an across-sample table or figure (property-based).

Hypothesis draws samples.csv rows and frames tables with any mix of statuses and of
finite, missing, infinite, zero, negative and extreme values (fps 30 to 1e6, radii from
micrometres to centimetres); every table and figure builder must complete, values that
physics forbids must flag their sample, and values a figure cannot draw must be named in
its notes. Figures are drawn at a tiny dpi to keep this fast.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from cavrheo import plots, tables
from cavrheo.contract import FRAME_COLUMNS, SAMPLE_COLUMNS, TABLE3_QUANTITIES, TABLE4_QUANTITIES

QUANTITIES = (
    "pc_kpa",
    "gc_j_m2",
    "t_init_s",
    "r0_mm",
    "r1_mm",
    "tau_ms",
    "fit_r2",
    "t_ar_turn_ms",
    "ar_at_turn",
    "t_gvg_min_ms",
    "deborah",
    "r_min_mm",
    "elastoadhesive_um",
    "elastocohesive_um",
    "t_collapse_s",
    "onset_frame",
)
# Figures cost ~0.5 s each to build and draw on a loaded 2-core machine: few examples.
PHASES = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink]
SETTINGS = settings(
    max_examples=40,
    deadline=None,
    phases=PHASES,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
FIGURE_SETTINGS = settings(SETTINGS, max_examples=6)

special = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-9, 1e9])
extreme = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
magnitude = st.floats(min_value=1e-6, max_value=1e4).map(float)  # um to cm in mm, etc.
value = st.one_of(special, extreme, magnitude, st.none())
rates = st.sampled_from([1.0, 500.0, 8000.0, 1e5])


@st.composite
def sample_rows(draw, min_size=1, max_size=8):
    n = draw(st.integers(min_size, max_size))
    rows = []
    for index in range(n):
        row = {
            "sample": f"s{index}",
            "gel": draw(st.sampled_from(["E", "VE", "X"])),
            "batch": draw(st.sampled_from([1, 2, "b3"])),
            "rate_ul_min": draw(rates),
            "status": draw(st.sampled_from(["ok", "flagged", "failed"])),
            "reason": draw(st.sampled_from(["", "no pressure log", "movie m.mp4: truncated"])),
        }
        for quantity in QUANTITIES:
            row[quantity] = draw(value)
        row["ar_turn_kind"] = draw(st.sampled_from(["minimum", "plateau", "none"]))
        rows.append(row)
    return rows


@st.composite
def frames_tables(draw):
    n = draw(st.integers(0, 40))
    fps = draw(st.sampled_from([30.0, 240.0, 270_000.0, 1e6]))
    scale_mm = draw(st.sampled_from([1e-3, 1.0, 10.0]))  # um-sized to cm-sized bubbles
    detected = np.array(draw(st.lists(st.integers(0, 1), min_size=n, max_size=n)), dtype=int)
    r = np.array(draw(st.lists(value, min_size=n, max_size=n)), dtype=float)
    with np.errstate(invalid="ignore"):
        r = np.where(np.isfinite(r), np.abs(r) % 10 * scale_mm, r)
    table = pd.DataFrame({column: np.full(n, np.nan) for column in FRAME_COLUMNS})
    table["frame"] = np.arange(n)
    table["time_s"] = np.arange(n) / fps
    table["detected"] = detected
    table["r_eff_mm"] = np.where(detected == 1, r, np.nan)
    table["ar"] = np.where(detected == 1, 1.0 + np.abs(np.nan_to_num(r, posinf=3)), np.nan)
    return table


def _draw(fig) -> None:
    fig.savefig(io.BytesIO(), format="png", dpi=12)
    plots.close_all()


def _samples_csv(rows) -> pd.DataFrame:
    """samples.csv as the figures job reads it back (a CSV round trip)."""
    table = tables.samples_table(rows)
    buffer = io.StringIO()
    table.to_csv(buffer, index=False)
    buffer.seek(0)
    return pd.read_csv(buffer)


@SETTINGS
@given(rows=sample_rows())
def test_tables_complete_and_flag_unphysical_values(rows):
    samples = tables.samples_table(rows)
    assert list(samples.columns[: len(SAMPLE_COLUMNS)]) == list(SAMPLE_COLUMNS)
    assert list(samples["sample"]) == [row["sample"] for row in rows], "a sample was lost"
    for row, (_, out) in zip(rows, samples.iterrows(), strict=True):
        for quantity in tables.LOWER_BOUNDS:
            v = row.get(quantity)
            if v is not None and not math.isnan(v) and (v <= 0 or math.isinf(v)):
                assert out["status"] != "ok", (quantity, v)
                assert quantity in out["reason"], (quantity, out["reason"])
        if row["status"] == "failed":
            assert out["status"] == "failed", "a failed sample was promoted"
    qc = tables.qc_table(samples)
    assert set(qc["sample"]) == set(samples.loc[samples["status"] != "ok", "sample"])
    for build, quantities in (
        (tables.table3, TABLE3_QUANTITIES),
        (tables.table4, TABLE4_QUANTITIES),
    ):
        table = build(samples)
        text = tables.to_markdown(table, title="t", quantities=quantities)
        assert text.startswith("### t")
        used = samples[samples["status"] != "failed"]
        assert int(table["n"].sum()) == len(used) if len(table) else len(used) == 0
        for quantity in quantities:
            column = f"{quantity}_mean"
            if column not in table:
                continue
            means = table[column].dropna()
            assert np.isfinite(means).all(), "an infinite value reached a mean"
            if quantity in tables.LOWER_BOUNDS:
                assert (means > tables.LOWER_BOUNDS[quantity]).all(), "unphysical mean"


def _fixtures(rows, frames):
    samples = _samples_csv(rows)
    ids = list(samples["sample"])
    by_sample = dict(zip(ids, frames, strict=False))
    traces = {
        s: pd.DataFrame({"time_s": t["time_s"], "pressure_kpa": t["r_eff_mm"]})
        for s, t in by_sample.items()
    }
    mechanics = {
        s: pd.DataFrame(
            {
                "time_ms": t["time_s"] * 1e3,
                "wall_stress_elastic_kpa": t["r_eff_mm"],
                "rp_elastic_kpa": t["ar"],
                "wall_stress_viscous_kpa": -t["r_eff_mm"],
                "rp_viscous_kpa": t["r_eff_mm"] * 1e6,
                "rp_surface_kpa": t["ar"],
                "rp_inertia_kpa": t["ar"],
                "pressure_kpa": t["r_eff_mm"],
            }
        )
        for s, t in by_sample.items()
    }
    return samples, ids, by_sample, traces, mechanics


@FIGURE_SETTINGS
@given(rows=sample_rows(), frames=st.lists(frames_tables(), min_size=8, max_size=8))
def test_across_sample_figures_complete_for_any_samples_and_frames(rows, frames):
    samples, ids, by_sample, traces, mechanics = _fixtures(rows, frames)
    rate = plots.rate_summary(samples)
    _draw(rate)
    used = samples[samples["status"] != "failed"]
    t_init = pd.to_numeric(used["t_init_s"], errors="coerce")
    if ((t_init <= 0) | np.isinf(t_init)).any():
        assert any(note.startswith("t_init_s") for note in rate.omitted), rate.omitted
    deborah = plots.ar_vs_deborah(samples)
    _draw(deborah)
    de = pd.to_numeric(used["deborah"], errors="coerce")
    if ((de <= 0) | np.isinf(de)).any():
        assert any(note.startswith("deborah") for note in deborah.omitted), deborah.omitted
    _draw(plots.pressure_traces(samples, traces, {}))
    _draw(plots.shape_vs_time(samples, by_sample))
    _draw(plots.growth_fits(samples))
    _draw(plots.fe_vs_rp(samples, mechanics))
    _draw(plots.recovered_vs_truth(samples, samples, ["pc_kpa", "r0_mm"]))


@FIGURE_SETTINGS
@given(rows=sample_rows(max_size=1), frames=st.lists(frames_tables(), min_size=1, max_size=1))
def test_per_sample_figures_complete_for_any_frames(rows, frames):
    samples, ids, by_sample, traces, mechanics = _fixtures(rows, frames)
    sample, table = ids[0], frames[0]
    _draw(plots.aligned(traces[sample], table, offset_s=0.01, sample=sample))
    t_ms = table["time_s"].to_numpy() * 1e3
    _draw(
        plots.growth(
            t_ms,
            table["r_eff_mm"].to_numpy(),
            table["ar"].to_numpy(),
            fit={"r0_mm": rows[0]["r0_mm"], "tau_ms": rows[0]["tau_ms"]},
            model_ms=t_ms,
            model_mm=table["r_eff_mm"].to_numpy(),
            turn={"kind": "minimum", "t_ms": rows[0]["t_ar_turn_ms"]},
            sample=sample,
        )
    )
    _draw(plots.stresses(mechanics[sample], sample=sample, model="fe_1d"))


@pytest.mark.parametrize("sheet_value", [np.nan, 0.0, -0.002])
def test_real_movie_without_log_or_fit_draws_the_rate_figure(sheet_value):
    """The issue's real movie: 270,000 fps, no pressure log, no growth fit.

    Its t_init_s is empty (no log), which left the log-scaled initiation-time axis with
    nothing positive: matplotlib raised "Data cannot be log-scaled because all values are
    <= 0" and the whole figures job failed. A zero or negative t_init (a bad clock) did
    the same.
    """
    row = dict.fromkeys(SAMPLE_COLUMNS, np.nan)
    row.update(
        sample="lab_270k",
        gel="E",
        batch=1,
        rate_ul_min=1000.0,
        status="flagged",
        reason="no pressure log",
        t_init_s=sheet_value,
        ar_turn_kind="none",
    )
    samples = _samples_csv([row])
    fig = plots.rate_summary(samples)
    _draw(fig)  # raised ValueError before the fix
    if sheet_value == sheet_value:
        assert samples.loc[0, "status"] == "flagged"
        assert "t_init_s" in samples.loc[0, "reason"]
        assert any("t_init_s: left out 1 not positive (log axis)" in n for n in fig.omitted)
    else:
        assert fig.omitted == []
    _draw(plots.ar_vs_deborah(samples))
    _draw(plots.growth_fits(samples))


def test_montage_takes_any_image_and_none():
    images = [
        np.zeros((1, 1), np.uint8),
        np.full((4, 6, 3), 200, np.uint8),
        np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000,
        np.array([[np.nan, 1.0]]),
    ]
    _draw(plots.montage(images, ["a", "b", "c", "d"]))
    _draw(plots.montage([], []))
