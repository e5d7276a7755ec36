"""Per-sample overrides (onset_frame, end_frame, roi_px), segment config keys, outlines.

A bad cell is named by row and column (on the validation the workflow calls); through
the CLI, an end frame before the onset and a bad segment key stop the run before any job; the overrides' effect is checked on a rendered demo sample and,
end to end, on one encoded sample through the segment rule.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import check_sheet, run_snakemake

from cavrheo import segment, synth
from cavrheo.validate import SheetError


def _add_columns(folder, header: str, a1: str, b1: str) -> None:
    sheet = folder / "samples.tsv"
    lines = sheet.read_text().splitlines()
    lines[0] += "\t" + header
    lines[1] += "\t" + a1
    lines[2] += "\t" + b1
    sheet.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("header", "a1", "expected"),
    [
        ("onset_frame", "abc", "row 2, column onset_frame: 'abc' is not a frame number >= 1"),
        ("onset_frame", "0", "row 2, column onset_frame: '0' is not a frame number >= 1"),
        ("end_frame", "2.5", "row 2, column end_frame: '2.5' is not a frame number >= 1"),
        ("roi_px", "1,2,3", "row 2, column roi_px: '1,2,3' is not x0,y0,x1,y1"),
        ("roi_px", "10,10,12,90", "row 2, column roi_px: '10,10,12,90' is not x0,y0,x1,y1"),
        ("transfer", "gama", "row 2, column transfer: 'gama' is not a transfer curve"),
    ],
)
def test_bad_override_cell_is_named(lab_folder, header, a1, expected):
    _add_columns(lab_folder, header, a1, "")
    with pytest.raises(SheetError) as err:
        check_sheet(lab_folder)
    assert expected in str(err.value)


def test_end_before_onset_and_bad_segment_key_are_named(lab_folder, tmp_path):
    _add_columns(lab_folder, "onset_frame\tend_frame", "30\t20", "\t")
    result = run_snakemake(tmp_path, "-n", "--config", f"data_dir={lab_folder}")
    assert result.returncode != 0
    message = result.stdout + result.stderr
    assert "row 2, column end_frame: 20 is not after onset_frame 30" in message
    extra = tmp_path / "bad.yaml"
    extra.write_text("segment: {min_coverage: 2.0}\n")
    folder2 = tmp_path / "w2"
    folder2.mkdir()
    result = run_snakemake(folder2, "-n", "--config", "data_dir=x", extra_config=extra)
    assert result.returncode != 0 and "min_coverage" in result.stdout + result.stderr
    extra.write_text("segment: {transfer: gama}\n")  # not a curve: the key is named
    result = run_snakemake(folder2, "-n", "--config", "data_dir=x", extra_config=extra)
    message = result.stdout + result.stderr
    assert result.returncode != 0 and "'gama'" in message and "transfer" in message


def test_override_columns_run_and_are_recorded(tmp_path):
    """One encoded demo sample through the segment rule with all five overrides."""
    lab = tmp_path / "lab"
    row = {"sample": "E_4000_b1", "gel": "E", "batch": 1, "rate_ul_min": 4000,
           "movie": "movies/E_4000_b1.mp4", "pressure": "logs/E_4000_b1.txt"}  # fmt: skip
    synth.write_sample(lab, row, seed=3)
    truth = synth.sample_truth("E_4000_b1", "E", 1, 4000.0, seed=3)
    end = truth.onset_frame + truth.n_growth - 3
    (lab / "samples.tsv").write_text(
        "sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tonset_frame\tend_frame\troi_px"
        "\treadout_ms\ttransfer\n"
        f"E_4000_b1\tE\t1\t4000\tmovies/E_4000_b1.mp4\t\t{truth.onset_frame}\t{end}\t"
        "100,20,600,350\t0\tbt709\n"
    )
    work = tmp_path / "work"
    work.mkdir()
    target = "results/frames/E_4000_b1.json"
    run_snakemake(work, "--cores", "1", "--config", f"data_dir={lab}", "--", target, check=True)
    meta = json.loads((work / target).read_text())
    assert meta["overrides"] == {"onset_frame": truth.onset_frame, "end_frame": end,
                                 "roi_px": [100, 20, 600, 350], "readout_ms": 0.0,
                                 "transfer": "bt709"}  # fmt: skip
    # The sheet's transfer replaces the curve the (linear-light) demo movie declares.
    assert meta["transfer"]["declared"] == "linear" and meta["transfer"]["used"] == "bt709:limited"
    assert meta["transfer"]["source"] == "sample sheet"
    # readout_ms 0 (a global shutter) replaces the config's auto: estimated, not applied
    assert meta["rolling_shutter"]["setting"] == 0.0 and not meta["rolling_shutter"]["applied"]
    assert meta["onset_frame"] == truth.onset_frame and meta["collapse_frame"] == end
    with np.load(work / "results" / "outlines" / "E_4000_b1.npz") as npz:
        index, offsets, x, y = (npz[k] for k in ("frame_index", "offsets", "x_px", "y_px"))
    assert index.dtype == np.int64 and offsets.dtype == np.int64 and x.dtype == np.float32
    assert len(offsets) == len(index) + 1 and offsets[-1] == len(x) == len(y)
    assert index.min() >= truth.onset_frame and index.max() < end
    # Full-frame coordinates: the points lie inside the ROI, around the true centre.
    table = synth.frame_truth_table(truth).set_index("frame")
    k = len(index) // 2
    px, py = x[offsets[k] : offsets[k + 1]], y[offsets[k] : offsets[k + 1]]
    assert px.min() >= 100 and px.max() <= 599 and py.min() >= 20 and py.max() <= 349
    cx = table.loc[index[k], "centroid_x_mm"] * 1000 / truth.um_per_px
    cy = table.loc[index[k], "centroid_y_mm"] * 1000 / truth.um_per_px
    fit = segment.fit_ellipse_direct(np.column_stack([px, py]))  # the needle hides the top
    assert abs(fit.cx_px - cx) < 0.5 and abs(fit.cy_px - cy) < 0.5


def test_roi_gives_the_same_measures_in_full_frame_coordinates():
    truth = synth.sample_truth("VE_2000_b2", "VE", 2, 2000.0, seed=7)
    full = segment.segment_movie(synth.iter_sample_frames(truth), fps=truth.fps,
                                 um_per_px=truth.um_per_px)  # fmt: skip
    roi = segment.segment_movie(synth.iter_sample_frames(truth), fps=truth.fps,
                                um_per_px=truth.um_per_px, roi_px=(60, 10, 620, 355))  # fmt: skip
    assert roi.onset_frame == full.onset_frame and roi.collapse_frame == full.collapse_frame
    both = full.frames.r_eff_mm.notna() & roi.frames.r_eff_mm.notna()
    assert both.sum() > 10
    rel = (roi.frames.r_eff_mm[both] / full.frames.r_eff_mm[both] - 1).abs()
    assert rel.max() < 1e-3
    dx = (roi.frames.centroid_x_mm[both] - full.frames.centroid_x_mm[both]).abs()
    assert dx.max() < 1e-3
    # The QC drawing of a cropped frame puts the ellipse where the bubble is in the crop.
    qc = roi.qc[-1]
    assert qc.offset_xy == (60, 10) and qc.image.shape == (345, 560)
    rgb = segment.draw_qc(np.zeros_like(qc.image), qc.row, um_per_px=truth.um_per_px,
                          offset_xy=qc.offset_xy)  # fmt: skip
    ys, xs = np.nonzero((rgb[..., 1] > 100) & (rgb[..., 0] < 100) & (rgb[..., 2] < 100))
    px_per_mm = 1000 / truth.um_per_px
    assert len(xs) > 50
    assert np.mean(xs) == pytest.approx(qc.row["centroid_x_mm"] * px_per_mm - 60, abs=1.5)
    assert np.mean(ys) == pytest.approx(qc.row["centroid_y_mm"] * px_per_mm - 10, abs=1.5)
    with pytest.raises(ValueError, match="onset_frame"):
        segment.segment_movie([], fps=240.0, um_per_px=36.0, onset_frame=0)
    bad = segment.segment_movie(synth.iter_sample_frames(truth), fps=truth.fps,
                                um_per_px=truth.um_per_px, roi_px=(0, 0, 9000, 10))  # fmt: skip
    assert not bad.ok and "roi_px" in bad.reason


def test_empty_outlines_file(tmp_path):
    path = tmp_path / "o" / "x.npz"
    segment.write_outlines(path, [])
    with np.load(path) as npz:
        assert len(npz["frame_index"]) == 0 and list(npz["offsets"]) == [0]
        assert npz["x_px"].dtype == np.float32 and len(npz["y_px"]) == 0
    assert [p.name for p in path.parent.iterdir()] == ["x.npz"]


def test_options_from_config_mapping():
    opts = segment.SegmentOptions.from_mapping({"n_confirm": 2, "min_coverage": 0.6})
    assert opts.n_confirm == 2 and opts.min_coverage == 0.6
    with pytest.raises(ValueError, match="unknown segment option"):
        segment.SegmentOptions.from_mapping({"max_residual_px": 0.35})
