"""The figures stage: the per-sample growth panel draws the recorded law over the frames,
a figure that cannot be drawn becomes a placeholder naming the error, the demo truth
is read only for the demo."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest

from cavrheo import figures
from cavrheo.growth import growth_law_mm
from cavrheo.io import write_json

FPS = 240.0
LAW = {"r0_mm": 0.8, "r1_mm": 1.6, "tau_ms": 30.0}


def _frames(onset: int = 10, n: int = 40) -> pd.DataFrame:
    frame = np.arange(onset + n + 5)
    t_s = frame / FPS
    grow = (frame >= onset) & (frame < onset + n)
    r = np.where(grow, growth_law_mm(t_s - onset / FPS, **LAW), np.nan)
    return pd.DataFrame(
        {"frame": frame, "time_s": t_s, "detected": grow.astype(int), "r_eff_mm": r, "ar": 1.2}
    )


def _kinetics(onset: int = 10, n: int = 40) -> dict:
    return {
        **LAW,
        "onset_frame": onset,
        "last_growth_frame": onset + n - 1,
        "growth_t0_movie_s": onset / FPS,
        "fit_r2": 1.0,
        "growth_law": "exponential",
        "ar_turn_kind": "none",
        "t_ar_turn_ms": None,
    }


def test_growth_panel_draws_the_recorded_law_through_its_frames():
    fig = figures.sample_growth(_kinetics(), _frames(), sample="S1")
    top, residual = fig.axes[0], fig.axes[1]
    points, model = top.lines[0], top.lines[1]
    t_ms, r_mm = points.get_xdata(), points.get_ydata()
    assert len(t_ms) == 40 and t_ms[0] == 0.0
    assert t_ms[-1] == pytest.approx(39 / FPS * 1e3)  # growth time in ms from the onset
    np.testing.assert_allclose(r_mm, growth_law_mm(t_ms / 1e3, **LAW), rtol=1e-12)
    np.testing.assert_allclose(model.get_ydata(), growth_law_mm(model.get_xdata() / 1e3, **LAW))
    # Frames drawn from the same law: the residuals (um) are interpolation error only.
    assert np.abs(residual.lines[0].get_ydata()).max() < 0.5
    assert "tau=30 ms" in top.get_title()


def test_growth_panel_without_a_window_is_empty_not_an_error():
    kinetics = {**_kinetics(), "onset_frame": None}
    fig = figures.sample_growth(kinetics, _frames(), sample="S1")
    assert len(fig.axes[0].lines[0].get_xdata()) == 0


def test_a_figure_that_cannot_be_drawn_becomes_a_placeholder(caplog):
    def broken(*_args):
        raise ValueError("no positive values")

    with caplog.at_level(logging.ERROR):
        data, omitted = figures.render(figures.Job(broken), "x.png", logging.getLogger("t"))
    assert data.startswith(b"\x89PNG")
    assert omitted == ["x.png could not be drawn: no positive values"]
    assert "x.png could not be drawn" in caplog.text


def test_jobs_name_every_output_and_the_truth_is_the_demos_only(tmp_path):
    jobs = figures.sample_figures(
        "S1", trace=pd.DataFrame(), frames=_frames(), align={"offset_s": 0.5},
        kinetics=_kinetics(), mechanics=pd.DataFrame(), mechanics_meta={},
    )  # fmt: skip
    assert list(jobs) == ["aligned", "growth", "stresses"]
    assert jobs["aligned"].kwargs["offset_s"] == 0.5 and jobs["stresses"].kwargs["model"] == "none"
    assert figures.demo_truth("", ["S1"]).empty
    write_json(tmp_path / "samples" / "S1.json", {"sample": "S1", "pc_kpa": 11.4})
    assert figures.demo_truth(tmp_path, ["S1"]).to_dict("records") == [
        {"sample": "S1", "pc_kpa": 11.4}
    ]
    summary = figures.summary_figures(
        pd.DataFrame(), traces={}, frames={}, aligns={"S1": {"offset_s": 0.5}}, mechanics={},
        truth=pd.DataFrame(),
    )  # fmt: skip
    outputs = {"pressure", "rate", "shape", "growth", "deborah", "stresses", "truth"}
    assert set(summary) == outputs
    assert summary["pressure"].args[2] == {"S1": 0.5}
