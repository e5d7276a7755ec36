"""Do two segmenters give the same results? The evidence that a speed change moved nothing.

Runs this tree's ``segment.segment_movie`` and another ``segment.py`` (e.g.
``git show main:src/cavrheo/segment.py > /tmp/s0.py``) on the same decoded frames of
several movies and compares everything they return: the frames table (every column),
the outline points, onset and collapse, and the QC frames kept. By hand::

    python benchmarks/bench_vision_same.py /tmp/s0.py            # 8 movies
    python benchmarks/bench_vision_same.py /tmp/s0.py --pre-s 2  # + the 2 s lead-in clips

Movies: the two growth-heavy 1080p clips of ``bench_vision.py --speed-only`` (H.264 64 Mb/s,
HEVC 40 Mb/s), two demo movies at 640x360 (CRF 16), and four independent-family scenes of
``bench_vision_families.py`` at 640x360 (textured rough with a flash frame, penny-shaped,
lobed, low contrast) plus its 512x128 laser-style strip (clipped past the frame height).

A float column that differs is reported with its largest relative difference; the exit
status is 1 when anything differs by more than ``--rtol`` (default 0: bit for bit).
Writes results/benchmarks/vision_same.csv (one row per movie and item compared).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd
from bench_vision import load_baseline
from bench_vision_families import FAMILIES, make_clip, make_laser_clip
from bench_vision_scenes import OUT, PHONE_BITRATE, clip

from cavrheo import segment, video

FAMILY_NAMES = ("textured_rough_1", "penny", "lobed", "low_contrast")


def movies(pre_s: float) -> list[tuple[str, object, float, float]]:
    """(name, path, fps, um_per_px) of every movie compared."""
    out = []
    for sample, kw in (
        ("E_8000_b1", dict(width_px=1920, height_px=1080, codec="libx264",
                           bitrate=PHONE_BITRATE["libx264"])),
        ("VE_4000_b1", dict(width_px=1920, height_px=1080, codec="libx265",
                            bitrate=PHONE_BITRATE["libx265"])),
        ("E_2000_b2", dict(width_px=640, height_px=360, crf=16)),
        ("VE_1000_b3", dict(width_px=640, height_px=360, crf=16)),
    ):  # fmt: skip
        path, truth = clip(sample, **kw)
        out.append(
            (f"{sample}_{kw['width_px']}x{kw['height_px']}", path, truth.fps, truth.um_per_px)
        )
        if pre_s > 0 and kw["width_px"] == 1920:
            path, truth = clip(sample, **kw, pre_s=pre_s)
            out.append((f"{sample}_1080_pre{pre_s:g}s", path, truth.fps, truth.um_per_px))
    families = {f.name: f for f in FAMILIES}
    for name in FAMILY_NAMES:
        path, _ = make_clip(families[name], 0, 360, 640)
        out.append((f"family_{name}_640x360", path, 240.0, 10.0))
    path, _ = make_laser_clip(0)
    out.append(("family_laser_512x128", path, 240.0, 10.0))
    return out


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| / max(|a|, |b|) over the finite pairs (0 where both are 0)."""
    scale = np.maximum(np.abs(a), np.abs(b))
    diff = np.abs(a - b)
    ok = scale > 0
    return float((diff[ok] / scale[ok]).max()) if ok.any() else 0.0


def compare_tables(a: pd.DataFrame, b: pd.DataFrame) -> list[tuple[str, str, float]]:
    """(column, verdict, largest relative difference) for every column of two tables."""
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return [("<shape>", f"{a.shape} {list(a.columns)} != {b.shape}", np.inf)]
    out = []
    for col in a.columns:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        if x.dtype.kind in "fc":
            same_nan = np.array_equal(np.isnan(x), np.isnan(y))
            fin = np.isfinite(x) & np.isfinite(y)
            if not same_nan:
                out.append((col, "NaN positions differ", np.inf))
            elif np.array_equal(x[fin], y[fin]):
                out.append((col, "identical", 0.0))
            else:
                out.append((col, "differs", _rel(x[fin], y[fin])))
        else:
            same = np.array_equal(x, y)
            out.append((col, "identical" if same else "differs", 0.0 if same else np.inf))
    return out


def compare(res_a, res_b) -> list[tuple[str, str, float]]:
    """Everything two ``MovieResult`` carry, item by item."""
    rows = compare_tables(res_a.frames, res_b.frames)
    for item in ("onset_frame", "collapse_frame", "ok", "reason", "n_frames"):
        va, vb = getattr(res_a, item), getattr(res_b, item)
        rows.append(
            (item, "identical" if va == vb else f"{va!r} != {vb!r}", 0.0 if va == vb else np.inf)
        )
    oa, ob = res_a.outlines, res_b.outlines
    if [i for i, _ in oa] != [i for i, _ in ob]:
        rows.append(("outlines", "frames differ", np.inf))
    else:
        worst, same = 0.0, True
        for (_, pa), (_, pb) in zip(oa, ob, strict=True):
            if pa.shape != pb.shape:
                worst, same = np.inf, False
                break
            if not np.array_equal(pa, pb):
                same, worst = False, max(worst, _rel(pa.astype(float), pb.astype(float)))
        rows.append(("outlines", "identical" if same else "differs", worst))
    qa, qb = res_a.qc, res_b.qc
    same_qc = [q.frame_index for q in qa] == [q.frame_index for q in qb] and all(
        compare_tables(pd.DataFrame([x.row]), pd.DataFrame([y.row])) == compare_tables(
            pd.DataFrame([x.row]), pd.DataFrame([x.row]))
        and np.array_equal(x.points_xy, y.points_xy) and np.array_equal(x.image, y.image)
        for x, y in zip(qa, qb, strict=True)
    )  # fmt: skip
    rows.append(("qc_frames", "identical" if same_qc else "differ", 0.0 if same_qc else np.inf))
    ba, bb = res_a.background, res_b.background
    same_bg = (ba is None) == (bb is None) and (ba is None or (
        np.array_equal(ba.image, bb.image) and np.array_equal(ba.needle_mask, bb.needle_mask)
        and np.array_equal(ba.small_mask, bb.small_mask)))  # fmt: skip
    rows.append(("background", "identical" if same_bg else "differs", 0.0 if same_bg else np.inf))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("baseline", metavar="SEGMENT_PY", help="the other segment.py")
    parser.add_argument("--pre-s", type=float, default=0.0,
                        help="also the 1080p clips with this lead-in (s) before the onset")  # fmt: skip
    parser.add_argument("--rtol", type=float, default=0.0,
                        help="largest relative difference of a float that still passes")  # fmt: skip
    args = parser.parse_args()
    baseline = load_baseline(args.baseline)
    table = []
    for name, path, fps, um in movies(args.pre_s):
        kw = dict(fps=fps, um_per_px=um)
        # Decoded twice (streamed, as the workflow does): a movie need not fit in memory.
        res_new = segment.segment_movie(video.iter_frames(path), **kw)
        res_old = baseline.segment_movie(video.iter_frames(path), **kw)
        rows = compare(res_new, res_old)
        table += [dict(movie=name, item=i, verdict=v, max_rel_diff=d) for i, v, d in rows]
        bad = [(i, v, d) for i, v, d in rows if v != "identical"]
        n = len(res_new.frames)
        summary = "identical" if not bad else "; ".join(f"{i}: {v} ({d:.2e})" for i, v, d in bad)
        print(f"{name}: {n} frames, onset {res_new.onset_frame}, collapse "
              f"{res_new.collapse_frame}, {int(res_new.frames.detected.sum())} detected: "
              f"{summary}", flush=True)  # fmt: skip
    out = pd.DataFrame(table)
    OUT.mkdir(parents=True, exist_ok=True)
    out.to_csv(OUT / "vision_same.csv", index=False)
    failed = out[(out.verdict != "identical") & ~(out.max_rel_diff <= args.rtol)]
    print(f"{out.movie.nunique()} movies, {len(out)} items compared, {len(failed)} beyond "
          f"rtol {args.rtol:g}")  # fmt: skip
    sys.exit(1 if len(failed) else 0)


if __name__ == "__main__":
    main()
