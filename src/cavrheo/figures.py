"""The ``figures`` stage: which figures are drawn, from which side files, and how a figure
that cannot be drawn is replaced.

The builders are in :mod:`cavrheo.plots`. Here each figure is a :class:`Job` (a builder and
its arguments), so the script only reads the inputs, asks for the jobs and writes what
:func:`render` returns.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cavrheo import plots
from cavrheo.contract import TABLE3_QUANTITIES, TABLE4_QUANTITIES
from cavrheo.io import figure_bytes, number, read_json
from cavrheo.sidecar import growth_law
from cavrheo.units import ms_to_s, s_to_ms
from cavrheo.window import growth_frames

__all__ = [
    "TRUTH_COLUMNS",
    "Job",
    "demo_truth",
    "render",
    "sample_figures",
    "sample_growth",
    "summary_figures",
]

# The per-sample quantities of Tables 3 and 4 drawn against the demo's truth, in panel
# order: Pc, Gc, t_init; R0, R1, tau (not R_min: the truth does not draw it); the AR turn
# and the GVG minimum.
TRUTH_COLUMNS = (*TABLE3_QUANTITIES[:3], *TABLE4_QUANTITIES[:3], *TABLE3_QUANTITIES[3:])


@dataclass(frozen=True)
class Job:
    """One figure: ``builder(*args, **kwargs)`` returns a matplotlib figure."""

    builder: Callable[..., Any]
    args: tuple = ()
    kwargs: dict[str, Any] = field(default_factory=dict)


def render(job: Job, name: str, logger=None) -> tuple[bytes, list[str]]:
    """PNG bytes of one figure and the notes on what it left out.

    A figure that cannot be drawn becomes a placeholder naming the error (logged with its
    traceback), so the other figures are kept. Writing is the caller's: a failed write
    (disk full, quota) must fail the job.
    """
    try:
        fig = job.builder(*job.args, **job.kwargs)
        data = figure_bytes(fig)  # matplotlib raises on unplottable data when rendering
    except Exception as err:  # noqa: BLE001 - one figure never stops the others
        if logger is not None:
            logger.exception("%s could not be drawn", name)
        fig = plots.placeholder(f"{name} could not be drawn: {err}")
        data = figure_bytes(fig)
    plots.close_all()
    return data, list(fig.omitted)


def demo_truth(truth_dir: str | Path, sample_ids: Sequence[str]) -> pd.DataFrame:
    """The demo's per-sample truth records (``{truth_dir}/samples/{sample}.json``); an
    empty table when ``truth_dir`` is empty (real data has no truth)."""
    if not truth_dir:
        return pd.DataFrame()
    return pd.DataFrame([read_json(Path(truth_dir) / "samples" / f"{s}.json") for s in sample_ids])


def sample_growth(kinetics: Mapping[str, Any], frames: pd.DataFrame, *, sample: str):
    """R_eff, the growth-law fit, residuals and AR of one sample's growth window."""
    law = growth_law(kinetics)
    t_ms = r_mm = ar = np.empty(0)
    model_ms = model_mm = None
    onset, last = kinetics.get("onset_frame"), kinetics.get("last_growth_frame")
    if last is not None and onset is not None:
        window = growth_frames(frames, onset_frame=onset, last_frame=last)
        t_ms = s_to_ms(window["time_s"].to_numpy() - kinetics["growth_t0_movie_s"])
        r_mm, ar = window["r_eff_mm"].to_numpy(), window["ar"].to_numpy()
        if len(t_ms) and np.isfinite(law.tau_ms):
            model_ms = np.linspace(0, t_ms.max(), 300)
            model_mm = law.radius_mm(ms_to_s(model_ms))
    fit = {"r0_mm": law.r0_mm, "r1_mm": law.r1_mm, "tau_ms": law.tau_ms}
    fit.update(r2=number(kinetics.get("fit_r2")), law=kinetics.get("growth_law"))
    turn = {"kind": kinetics.get("ar_turn_kind"), "t_ms": number(kinetics.get("t_ar_turn_ms"))}
    return plots.growth(
        t_ms, r_mm, ar, fit=fit, model_ms=model_ms, model_mm=model_mm, turn=turn, sample=sample
    )


def sample_figures(
    sample: str,
    *,
    trace: pd.DataFrame,
    frames: pd.DataFrame,
    align: Mapping[str, Any],
    kinetics: Mapping[str, Any],
    mechanics: pd.DataFrame,
    mechanics_meta: Mapping[str, Any],
) -> dict[str, Job]:
    """The per-sample figures by file suffix (``{sample}_{suffix}.png``)."""
    aligned = Job(
        plots.aligned,
        (trace, frames),
        {
            "offset_s": number(align.get("offset_s")),
            "sample": sample,
            "t_onset_movie_s": number(align.get("t_onset_movie_s")),
        },
    )
    model = mechanics_meta.get("model") or "none"
    return {
        "aligned": aligned,
        "growth": Job(sample_growth, (kinetics, frames), {"sample": sample}),
        "stresses": Job(plots.stresses, (mechanics,), {"sample": sample, "model": model}),
    }


def summary_figures(
    samples: pd.DataFrame,
    *,
    traces: Mapping[str, pd.DataFrame],
    frames: Mapping[str, pd.DataFrame],
    aligns: Mapping[str, Mapping[str, Any]],
    mechanics: Mapping[str, pd.DataFrame],
    truth: pd.DataFrame,
) -> dict[str, Job]:
    """The across-sample figures by the rule's output name; ``truth`` is the demo's
    per-sample truth records (empty for real data)."""
    offsets = {s: a.get("offset_s") for s, a in aligns.items()}
    return {
        "pressure": Job(plots.pressure_traces, (samples, traces, offsets)),
        "rate": Job(plots.rate_summary, (samples,)),
        "shape": Job(plots.shape_vs_time, (samples, frames)),
        "growth": Job(plots.growth_fits, (samples,)),
        "deborah": Job(plots.ar_vs_deborah, (samples,)),
        "stresses": Job(plots.fe_vs_rp, (samples, mechanics)),
        "truth": Job(plots.recovered_vs_truth, (samples, truth, list(TRUTH_COLUMNS))),
    }
