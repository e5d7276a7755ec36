"""Is the polarity probe (``segment: bright_bubble: auto``) right on every generator?

Run by hand::

    python benchmarks/bench_vision_polarity.py --make-only         # render the movies
    python benchmarks/bench_vision_polarity.py                     # decide + compare
    python benchmarks/bench_vision_polarity.py --sources redteam3 --compare bright

Movies (kept under ``--keep``, default /tmp/polarity/m; rendered once): every movie of
the three red-team generators (``bench_vision_redteam.py`` incl. its laser strips,
``_redteam2.py`` incl. its 1080p ones, ``_redteam3.py`` incl. its break-point families
``dyed_gel_8``, ``dyed_gel_4``, ``lowbit_600k`` and its 720p / 1080p ones), the
families benchmark (``bench_vision_families.py``: 8 families x 3 at 640x360, x 1 at
1080p, 3 laser strips), the 36 demo samples at 640x360 (CRF 16, ``bench_vision_scenes``)
and the two 1080p phone-rate demo clips of ``bench_vision_same.py``. The known polarity:
redteam2's ``bright`` family is dark field (the lab sets ``bright_bubble: true``), every
other one transmitted light. Dark-field variants made here (``*_inv``): redteam3's
``lens_spot``, ``vignette``, ``ae_pump``, ``drift``, ``denoise_usm``, ``lowbit`` and
``lowbit_600k`` movies with the encoder's input inverted (255 - v: a bright bubble and
a bright needle on a dark gel, the same codec), and four demo samples inverted before
the encoder (CRF 16, and one at 250 kb/s: no noise left after the codec).

For each movie the frames are decoded once; the probe alone (:class:`_PolarityProbe` on
every frame, as ``_segment_frames`` offers them) gives the decision and its CPU; then
``segment_movie`` with ``bright_bubble: auto`` and with the known setting (``false`` or
``true``) are compared item by item (``bench_vision_same.compare``: frames table,
outlines, onset, collapse, QC frames, background). Writes
``results/benchmarks/polarity_movies.csv`` (one row per movie), ``polarity_tally.csv``
(per source: movies, decided bright / dark / undecided, wrong, frames differing) and
``polarity.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks"
sys.path.insert(0, str(ROOT / "benchmarks"))

RT3_INVERTED = ("lens_spot", "vignette", "ae_pump", "drift", "denoise_usm", "lowbit",
                "lowbit_600k")  # fmt: skip
DEMO_INVERTED = (("E_2000_b2", None), ("VE_1000_b3", None), ("E_8000_b1", None),
                 ("VE_4000_b1", "250k"))  # fmt: skip


def _redteam1(keep: Path):
    import bench_vision_redteam as rt

    folder = keep / "redteam1"
    folder.mkdir(parents=True, exist_ok=True)
    for sc in rt.family_scenes(2, True):
        ext = ".mov" if sc.codec == "hevc_mov" else ".mp4"
        path = folder / f"{sc.name}{ext}"
        if _missing(path):
            continue
        if not path.exists():
            rt.make_movie(sc, folder, render=True)
        yield dict(source="redteam1", family=sc.family, movie=sc.name, path=path, fps=rt.FPS,
                   um_per_px=sc.um_per_px, bright=False)  # fmt: skip
    for seed in (1000, 1001):
        if NO_RENDER["on"] and not list(folder.glob(f"laser_*{seed}*")):
            continue
        path, _ = rt.make_laser(seed, folder)
        yield dict(source="redteam1", family="laser", movie=path.stem, path=path,
                   fps=rt.LASER["fps"], um_per_px=rt.LASER["um_per_px"], bright=False)  # fmt: skip


def _redteam2(keep: Path):
    import bench_vision_redteam2 as rt2

    folder = keep / "redteam2"
    for sc in rt2.family_scenes(2, True):
        if _missing(folder / f"{sc.name}{rt2.suffix(sc)}"):
            continue
        path, _ = rt2.make_movie(sc, folder, render=True)
        yield dict(source="redteam2", family=sc.family, movie=sc.name, path=path, fps=sc.fps,
                   um_per_px=sc.um_per_px, bright=sc.lens == "bright")  # fmt: skip


class _InvertingEncoder:
    """redteam3's encoder with its input inverted (255 - v; 10-bit: 1023 - v)."""

    def __init__(self, base, path, sc, color):
        self._enc = base(path, sc, color)

    def write(self, frame: np.ndarray) -> None:
        if frame.dtype == np.uint8:
            self._enc.write(255 - frame)
        else:  # 10-bit values << 6 in gray16le
            self._enc.write(((1023 - (frame >> 6)) << 6).astype("<u2"))

    def close(self) -> None:
        self._enc.close()


def _redteam3(keep: Path):
    import bench_vision_redteam3 as rt3

    folder = keep / "redteam3"
    todo = rt3.scenes(2, True)
    for sc in todo:
        if _missing(rt3.movie_path(sc, folder)):
            continue
        path, _ = rt3.make_movie(sc, folder, reuse=True)
        yield dict(source="redteam3", family=sc.family, movie=sc.name, path=path, fps=rt3.FPS,
                   um_per_px=sc.px_um, bright=False)  # fmt: skip
    base = rt3.Encoder
    for sc in todo:
        if sc.family not in RT3_INVERTED:
            continue
        inv = replace(sc, family=f"{sc.family}_inv")
        if _missing(rt3.movie_path(inv, folder)):
            continue
        rt3.Encoder = lambda path, s, color: _InvertingEncoder(base, path, s, color)
        try:
            path, _ = rt3.make_movie(inv, folder, reuse=True)
        finally:
            rt3.Encoder = base
        yield dict(source="redteam3_inv", family=inv.family, movie=inv.name, path=path,
                   fps=rt3.FPS, um_per_px=sc.px_um, bright=True)  # fmt: skip


def _families(keep: Path):
    import bench_vision_families as fam_bench

    fam_bench.CLIPS = keep / "families"
    for fam in fam_bench.FAMILIES:
        for h, w, seeds in ((360, 640, range(3)), (1080, 1920, range(1))):
            for seed in seeds:
                if _missing(fam_bench.CLIPS / f"family_{fam.name}_{w}x{h}_s{seed}.mp4"):
                    continue
                path, _ = fam_bench.make_clip(fam, seed, h, w)
                yield dict(source="families", family=fam.name, movie=path.stem, path=path,
                           fps=240.0, um_per_px=23040 / w, bright=False)  # fmt: skip
    for seed in range(3):
        if _missing(fam_bench.CLIPS / f"family_laser_512x128_s{seed}.mp4"):
            continue
        path, _ = fam_bench.make_laser_clip(seed)
        yield dict(source="families", family="laser", movie=path.stem, path=path, fps=240.0,
                   um_per_px=10.0, bright=False)  # fmt: skip


def _demo(keep: Path):
    import bench_vision_scenes as scenes

    from cavrheo import synth

    scenes.CLIPS = keep / "demo"
    for sample in scenes.demo_samples():
        path, truth = scenes.clip(sample, width_px=640, height_px=360, crf=16)
        yield dict(source="demo", family=sample.split("_")[0], movie=path.stem, path=path,
                   fps=truth.fps, um_per_px=truth.um_per_px, bright=False)  # fmt: skip
    for sample, codec in (("E_8000_b1", "libx264"), ("VE_4000_b1", "libx265")):
        path, truth = scenes.clip(sample, width_px=1920, height_px=1080, codec=codec,
                                  bitrate=scenes.PHONE_BITRATE[codec])  # fmt: skip
        yield dict(source="demo", family="phone_1080", movie=path.stem, path=path,
                   fps=truth.fps, um_per_px=truth.um_per_px, bright=False)  # fmt: skip
    for sample, rate in DEMO_INVERTED:
        truth = scenes.truth_of(sample, 640, 360)
        tag = "crf16" if rate is None else f"b{rate}"
        path = keep / "demo" / f"{sample}_640x360_{tag}_inv.mp4"
        if not path.exists():
            synth.write_movie(path, (255 - f for f in synth.iter_sample_frames(truth)),
                              width_px=640, height_px=360, n_frames=truth.n_frames,
                              fps=truth.fps, crf=16, bitrate=rate)  # fmt: skip
        yield dict(source="demo_inv", family="demo_inv" if rate is None else "demo_inv_lowbit",
                   movie=path.stem, path=path, fps=truth.fps, um_per_px=truth.um_per_px,
                   bright=True)  # fmt: skip


NO_RENDER = {"on": False}  # --no-render: movies not yet on disk are left out


def _missing(path: Path) -> bool:
    return NO_RENDER["on"] and not path.exists()


SOURCES = {"redteam1": _redteam1, "redteam2": _redteam2, "redteam3": _redteam3,
           "families": _families, "demo": _demo}  # fmt: skip


def probe_only(module, frames: list, opts) -> tuple[bool | None, dict, float]:
    """A segment module's probe on the frames as ``_segment_frames`` offers them (no
    tracker: it stops at its decision or the movie's end): (bright or None, its evidence,
    CPU seconds)."""
    t0 = time.process_time()
    probe = module._PolarityProbe(opts)
    for index, frame in enumerate(frames):
        if probe.offer(index, frame) == "decided":
            break
    cpu = time.process_time() - t0
    return probe.bright, probe.evidence(), cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", type=Path, default=Path("/tmp/polarity/m"))
    ap.add_argument("--sources", default=",".join(SOURCES), help="comma-separated subset")
    ap.add_argument("--make-only", action="store_true", help="render the movies, no more")
    ap.add_argument("--compare", default="all", choices=["all", "bright", "none"],
                    help="segment with auto and the known setting and compare: every movie, "
                    "those decided or known bright, none")  # fmt: skip
    ap.add_argument("--tag", default="", help="suffix of the output files")
    ap.add_argument("--baseline", default="", metavar="SEGMENT_PY",
                    help="another segment.py whose probe is run and timed beside this one")  # fmt: skip
    ap.add_argument("--merge", default="", metavar="TAG,...",
                    help="only combine earlier runs' polarity_movies{TAG}.csv (a run that "
                    "compared the movie wins, then the first) into the --tag tally and chart")  # fmt: skip
    ap.add_argument("--no-render", action="store_true",
                    help="leave out the movies not yet rendered (another run renders them)")  # fmt: skip
    args = ap.parse_args()
    NO_RENDER["on"] = args.no_render
    if args.merge:
        parts = [pd.read_csv(OUT / f"polarity_movies{t}.csv") for t in args.merge.split(",")]
        table = pd.concat(parts, ignore_index=True)
        if "identical" in table:  # a run that compared the movie wins, then the first
            order = table.identical.isna().astype(int)
            table = table.iloc[np.argsort(order.to_numpy(), kind="stable")]
        table = table.drop_duplicates("movie", keep="first")
        write(table, args.tag)
        return
    import yaml

    from cavrheo import segment, video

    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["segment"]
    known = set(segment.SegmentOptions.__dataclass_fields__)  # (rolling_shutter_*: the stage's)
    cfg = {k: v for k, v in cfg.items() if k in known}
    opts = segment.SegmentOptions.from_mapping(cfg, bright_bubble="auto")
    base = base_opts = None
    if args.baseline:
        from bench_vision import load_baseline

        base = load_baseline(args.baseline)
        names = set(base.SegmentOptions.__dataclass_fields__)
        base_opts = base.SegmentOptions.from_mapping(
            {k: v for k, v in cfg.items() if k in names}, bright_bubble="auto"
        )
    rows = []
    for name in args.sources.split(","):
        for item in SOURCES[name](args.keep):
            if args.make_only:
                print(f"{item['source']:12s} {item['movie']}", flush=True)
                continue
            try:
                frames = list(video.iter_frames(str(item["path"])))
            except video.MovieError as err:  # (a movie another run is still writing)
                print(f"skipped {item['movie']}: {err}", flush=True)
                continue
            bright, ev, cpu = probe_only(segment, frames, opts)
            decided = {None: "undecided", True: "bright", False: "dark"}[bright]
            want = "bright" if item["bright"] else "dark"
            row = {k: v for k, v in item.items() if k != "path"}
            row.update(n_frames=len(frames), size=f"{frames[0].shape[1]}x{frames[0].shape[0]}",
                       decided=decided, wrong=decided not in (want, "undecided"),
                       missed=decided == "undecided" and want == "bright",
                       probe_cpu_ms=1000 * cpu, z=ev.get("z", np.nan),
                       frames_decided=str(ev.get("frames", "")),
                       reason=str(ev.get("reason", ""))[:160])  # fmt: skip
            if base is not None:  # the other probe, interleaved (same frames, same load)
                b_bright, b_ev, b_cpu = probe_only(base, frames, base_opts)
                row.update(base_decided={None: "undecided", True: "bright", False: "dark"}[b_bright],
                           base_probe_cpu_ms=1000 * b_cpu, base_z=b_ev.get("z", np.nan))  # fmt: skip
            compared = args.compare == "all" or (
                args.compare == "bright" and (item["bright"] or decided == "bright")
            )
            if compared:
                kw = dict(fps=item["fps"], um_per_px=item["um_per_px"], prefetch=0,
                          segmenter_nice=0)  # fmt: skip
                t0 = time.process_time()
                res_auto = segment.segment_movie(frames, options=opts, **kw)
                t1 = time.process_time()
                res_set = segment.segment_movie(frames, options=replace(opts,
                                                bright_bubble=item["bright"]), **kw)  # fmt: skip
                t2 = time.process_time()
                from bench_vision_same import compare

                diff = [(i, v) for i, v, _ in compare(res_auto, res_set) if v != "identical"]
                row.update(identical=not diff, differs="; ".join(f"{i}: {v}" for i, v in diff)[:200],
                           inverted=res_auto.polarity.get("inverted"),
                           auto_cpu_s=t1 - t0, set_cpu_s=t2 - t1,
                           onset=res_auto.onset_frame, quality_ok=int(
                               (res_auto.frames.quality == "ok").sum()))  # fmt: skip
            rows.append(row)
            print(f"{row['source']:12s} {row['movie']:34s} {decided:9s} want {want:6s} "
                  f"z {row['z']:9.1f} frames {row['frames_decided']:14s} probe "
                  f"{row['probe_cpu_ms']:6.1f} ms"
                  + ("" if base is None else
                     f" (base {row['base_decided']} {row['base_probe_cpu_ms']:6.1f} ms)")
                  + ("" if not compared else
                     f"  same {row['identical']} onset {row['onset']} {row['differs'][:80]}")
                  + (f"  [{row['reason'][:90]}]" if decided == "undecided" else ""),
                  flush=True)  # fmt: skip
    if not args.make_only:
        write(pd.DataFrame(rows), args.tag)


def write(table: pd.DataFrame, tag: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / f"polarity_movies{tag}.csv", index=False)
    tally = tally_of(table)
    tally.to_csv(OUT / f"polarity_tally{tag}.csv", index=False)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(tally.to_string(index=False))
    chart(tally, OUT / f"polarity{tag}.png")


def tally_of(table: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (source, want), t in table.groupby(["source", "bright"], sort=False):
        row = {"source": source, "polarity": "dark field" if want else "transmitted",
               "movies": len(t), "bright": int((t.decided == "bright").sum()),
               "dark": int((t.decided == "dark").sum()),
               "undecided": int((t.decided == "undecided").sum()),
               "wrong": int(t.wrong.sum()), "bright_missed": int(t.missed.sum()),
               "probe_cpu_ms_median": round(float(t.probe_cpu_ms.median()), 2)}  # fmt: skip
        if "base_decided" in t:
            row["base_wrong"] = int((t.base_decided == ("dark" if want else "bright")).sum())
            row["base_bright_missed"] = int(((t.base_decided != "bright") & want).sum())
            row["base_probe_cpu_ms_median"] = round(float(t.base_probe_cpu_ms.median()), 2)
        if "identical" in t:
            done = t.identical.notna()
            row["compared"] = int(done.sum())
            row["frames_differ"] = int((t.identical[done] == False).sum())  # noqa: E712
        out.append(row)
    total = pd.DataFrame(out)
    sums = total.drop(
        columns=["source", "polarity", "probe_cpu_ms_median", "base_probe_cpu_ms_median"],
        errors="ignore",
    ).sum()
    return pd.concat([total, pd.DataFrame([{"source": "all", "polarity": "", **sums}])],
                     ignore_index=True)  # fmt: skip


def chart(tally: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = tally[tally.source != "all"]
    labels = [f"{s}\n({p})" for s, p in zip(t.source, t.polarity, strict=True)]
    x = np.arange(len(t))
    fig, ax = plt.subplots(figsize=(10, 3.8))
    bottom = np.zeros(len(t))
    for col, colour in (("bright", "tab:orange"), ("dark", "tab:blue"),
                        ("undecided", "tab:gray")):  # fmt: skip
        v = t[col].to_numpy(float)
        ax.bar(x, v, bottom=bottom, color=colour, label=f"decided {col}"
               if col != "undecided" else "undecided (-> false)")  # fmt: skip
        bottom += v
    for xi, (w, m) in enumerate(zip(t.wrong, t.bright_missed, strict=True)):
        if w or m:
            ax.text(xi, bottom[xi] + 0.5, f"wrong {w}, missed {m}", ha="center", color="red",
                    fontsize=7)  # fmt: skip
    if "compared" in t:
        for xi, (c, d) in enumerate(zip(t.compared, t.frames_differ, strict=True)):
            if c:
                ax.text(xi, bottom[xi] + 2.0, f"frames != set: {d}/{c}", ha="center",
                        color="red" if d else "k", fontsize=7)  # fmt: skip
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("movies")
    ax.set_title("bright_bubble: auto, decision per movie (red: wrong polarity, a missed "
                 "dark field, frames unlike the option set by hand)", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    main()
