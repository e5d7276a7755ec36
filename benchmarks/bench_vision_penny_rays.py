"""Edge-on pennies at AR >= 8: how much of the R_eff error is the rays' angular sampling.

By hand (a few seconds)::

    python benchmarks/bench_vision_penny_rays.py [--ars 4,8,12]

For the ``penny_ar`` family of ``bench_vision_scenes`` (tip exponent 1, peak semi-major
axis 0.3 x the frame width, sample rep 0), 5 frames before the peak:

1. ``polygon``: the exact drawn outline sampled at n equal angles about its centre and
   joined by straight lines: the perimeter, area and R_eff lost by the sampling alone.
2. ``frame``: ``segment.measure_frame`` on that frame from the true centre, with
   ``max_rays`` = n (``min_rays`` = min(96, n)).
3. ``movie``: ``segment.segment_movie`` with those options, median R_eff error over the
   growth frames measured, and the recall.

Prints one line per (AR, n); writes nothing.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from bench_vision_scenes import family_truth

from cavrheo import segment, synth
from cavrheo.synth import scene


def _polygon(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return area, float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ars", default="4,8,12", help="comma-separated penny ARs")
    parser.add_argument("--rays", default="128,256,512", help="comma-separated max_rays")
    args = parser.parse_args()
    for ar in (float(v) for v in args.ars.split(",")):
        truth = family_truth("penny_ar", ar, 0)
        frames = list(synth.iter_sample_frames(truth))
        table = synth.frame_truth_table(truth).set_index("frame")
        growth = table.index[table.phase == "growth"]
        model = segment.build_background(np.mean(frames[:10], axis=0), n_frames=10)
        f = truth.peak_frame - 5
        state = synth.ellipse_at(truth, (f - truth.onset_frame) / truth.fps)
        th = np.linspace(-math.pi, math.pi, 20000, endpoint=False)
        r = scene.outline_polar_radius(state, th)
        a0, p0 = _polygon(r * np.cos(th), r * np.sin(th))
        for n in (int(v) for v in args.rays.split(",")):
            t = np.linspace(-math.pi, math.pi, n, endpoint=False) + 0.01
            rr = scene.outline_polar_radius(state, t)
            a, p = _polygon(rr * np.cos(t), rr * np.sin(t))
            opts = segment.SegmentOptions(max_rays=n, min_rays=min(96, n))
            m = segment.measure_frame(frames[f], model, centre_xy_px=(state.cx_px, state.cy_px),
                                      radius_px=state.a_px, options=opts)  # fmt: skip
            res = segment.segment_movie(frames, fps=truth.fps, um_per_px=truth.um_per_px,
                                        options=opts)  # fmt: skip
            got = res.frames.set_index("frame")
            rel = 100 * (got.r_eff_mm[growth] / table.r_eff_mm[growth] - 1)
            print(
                f"AR {ar:g} (a {state.a_px:.0f} px, b {state.b_px:.1f} px), {n} rays: "
                f"polygon P {100 * (p / p0 - 1):+.2f} % A {100 * (a / a0 - 1):+.2f} % "
                f"R_eff {100 * ((a / p) / (a0 / p0) - 1):+.2f} %; "
                f"frame ({'ok' if m.ok else 'not ok'}) P {100 * (m.perimeter_px / p0 - 1):+.2f} % "
                f"A {100 * (m.area_px2 / a0 - 1):+.2f} % "
                f"R_eff {100 * (m.r_eff_px / (2 * a0 / p0) - 1):+.2f} %; "
                f"movie R_eff median {rel.median():+.2f} % recall {rel.notna().mean():.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
