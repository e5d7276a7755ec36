"""The transfer curve where the sub-pixel edge is placed (cavrheo.transfer, segment step 4/6b).

A lens rendered in light, blurred, then encoded with a known transfer (no codec): the
grey-level half level puts the edge ~0.3 PSF sd inside it (R_eff -0.4 to -0.6 %); with the
curve given the error is ~0. The curve a container or bitstream declares is read from a
tiny ffmpeg clip's ``color_trc`` (H.264 / HEVC VUI written by x264 / x265, MJPEG's full
range); an untagged file is linear; a bad setting names the key or the sheet's cell.
"""

from __future__ import annotations

import math
import subprocess

import cv2
import numpy as np
import pytest

from cavrheo import segment, transfer, video


def _lens_light(radius_px, sigma_px, *, fade=0.0, shape=(360, 640), ss=4):
    """Light image (background 0.8) of a lens: a dark rim (transmission 0.16, rising by
    ``fade`` toward its inner end at 0.4 r) around a bright centre (0.8), a Gaussian PSF
    of sd ``sigma_px``; 4 x 4 sub-pixel fill. Returns the image and the centre."""
    h, w = shape
    cx, cy = w / 2 + 0.17, h / 2 + 0.3
    yy, xx = np.mgrid[0 : h * ss, 0 : w * ss]
    r = np.hypot((xx + 0.5) / ss - 0.5 - cx, (yy + 0.5) / ss - 0.5 - cy)
    inner = 0.4 * radius_px
    t = np.ones_like(r)
    rim = (r <= radius_px) & (r > inner)
    t[rim] = 0.16 + fade * (radius_px - r[rim]) / (radius_px - inner)
    t[r <= inner] = 0.8
    light = cv2.resize(t, (w, h), interpolation=cv2.INTER_AREA) * 0.8
    return cv2.GaussianBlur(light, (0, 0), sigma_px), (cx, cy)


def _r_eff_error_pct(light, centre, radius_px, encode: str, **options) -> float:
    curve = transfer.parse_transfer(encode)
    frame = np.clip(np.rint(curve.code(light)), 0, 255).astype(np.uint8)
    bg = np.full(light.shape, float(np.rint(curve.code(0.8))), dtype=np.float32)
    opts = segment.SegmentOptions(**options)
    m = segment.measure_frame(frame, segment.build_background(bg), centre_xy_px=centre,
                              radius_px=radius_px, options=opts, path="robust")  # fmt: skip
    assert m.ok, m.reason
    return 100.0 * (m.r_eff_px / radius_px - 1.0)


@pytest.mark.parametrize("encode", ["bt709", "2.2"])
def test_known_transfer_removes_the_half_level_bias(encode):
    light, centre = _lens_light(60.0, 1.2)
    before = _r_eff_error_pct(light, centre, 60.0, encode, transfer="linear", fading_rim=False)
    after = _r_eff_error_pct(light, centre, 60.0, encode, transfer=encode)
    # Grey-level half level: ~0.3 PSF sd (0.36 px) inside the edge.
    assert before < -0.4, before
    assert abs(after) < 0.06, after
    # In linear light the linear curve is already right, and the curve changes nothing.
    linear = _r_eff_error_pct(light, centre, 60.0, "linear", transfer="linear")
    assert abs(linear) < 0.06, linear


def test_fading_rim_level_puts_the_edge_back():
    """A rim brightening inward (a thick lens) puts the half level outside the edge."""
    light, centre = _lens_light(60.0, 1.2, fade=0.6)
    off = _r_eff_error_pct(light, centre, 60.0, "bt709", transfer="bt709", fading_rim=False)
    on = _r_eff_error_pct(light, centre, 60.0, "bt709", transfer="bt709", fading_rim=True)
    assert off > 0.1, off
    assert abs(on) < 0.5 * off, (off, on)


def test_transfer_curves_round_trip_and_parse():
    grey = np.linspace(16.0, 235.0, 50)
    for spec in ("linear", "bt709", "srgb", "hlg", "pq", "2.2", "gamma 2.4:full"):
        curve = transfer.parse_transfer(spec)
        g = grey if curve.black == 16.0 else np.linspace(0.0, 255.0, 50)
        # PQ's inverse EOTF at L = 0 is c1^m2 = 7e-7 (its EOTF clips it to 0): 2e-4 grey
        atol = 1e-3 if spec == "pq" else 1e-9
        assert np.allclose(curve.code(curve.light(g)), g, atol=atol), spec
    bt709 = transfer.parse_transfer("bt709")
    assert bt709.light(16 + 219 * 0.081) == pytest.approx(0.018, rel=5e-3)  # the linear toe
    assert transfer.parse_transfer("gamma 2.2") == transfer.parse_transfer("2.2")
    for bad in ("gama", "bt709:tv", "9", ""):
        with pytest.raises(ValueError, match="transfer"):
            transfer.parse_transfer(bad)
    with pytest.raises(ValueError, match="segment option transfer"):
        segment.SegmentOptions(transfer="bt.709")
    assert segment.SegmentOptions.from_mapping({"transfer": 2.2}).transfer == "2.2"


def _pq_movie_grey(scene_light):
    """BT.2100's reference PQ chain, written from the standard: scene light (0..1) ->
    display cd/m^2 = 100 E'709(59.5208 L)^2.4 (the OOTF) -> ST 2084 inverse EOTF ->
    limited-range grey levels."""
    x = 59.5208 * np.asarray(scene_light, dtype=np.float64)
    v = np.where(x < 0.018, 4.5 * x, 1.099 * np.maximum(x, 0.018) ** 0.45 - 0.099)
    y = (100.0 * v**2.4 / 10000.0) ** (2610 / 16384)
    e = ((0.8359375 + 18.8515625 * y) / (1.0 + 18.6875 * y)) ** 78.84375
    return 16.0 + 219.0 * e


def test_pq_curve_and_edge():
    """SMPTE ST 2084 read back to scene light: the EOTF's reference points through the
    reference OOTF; a lens at 200 cd/m^2 in a PQ movie reads ~1 % small in grey levels
    and right with ``pq`` (display light alone would read +0.25 %)."""
    pq = transfer.parse_transfer("pq")
    for signal, cd_m2 in ((0.5, 92.2457), (0.5807, 203.02), (0.75, 983.378)):
        grey = 16.0 + 219.0 * signal
        assert _pq_movie_grey(pq.light1(grey)) == pytest.approx(grey, abs=1e-3), signal
        x = 59.5208 * pq.light1(grey)
        assert 100.0 * (1.099 * x**0.45 - 0.099) ** 2.4 == pytest.approx(cd_m2, rel=1e-4)
    assert pq.light1(235.0) == pytest.approx(1.0, abs=1e-5) and pq.light1(16.0) == 0.0
    assert pq.code1(pq.light1(100.0)) == pytest.approx(100.0)
    light, centre = _lens_light(60.0, 1.2)
    scene = light / 0.8 * 0.0303  # background 0.0303: 200 cd/m^2 on the display
    frame = np.clip(np.rint(_pq_movie_grey(scene)), 0, 255).astype(np.uint8)
    bg = np.full(light.shape, float(np.rint(_pq_movie_grey(0.0303))), dtype=np.float32)
    err = {}
    for curve in ("linear", "pq"):
        m = segment.measure_frame(frame, segment.build_background(bg), centre_xy_px=centre,
                                  radius_px=60.0, options=segment.SegmentOptions(transfer=curve),
                                  path="robust")  # fmt: skip
        assert m.ok, m.reason
        err[curve] = 100.0 * (m.r_eff_px / 60.0 - 1.0)
    assert err["linear"] < -0.8, err
    assert abs(err["pq"]) < 0.15, err


def test_trc_codes_and_the_untagged_default():
    """H.273 codes: PQ, BT.1361 (BT.709's curve on 0..1), SMPTE 428 (a power 2.6) are
    modelled; the two log curves are read but not modelled (untagged, with the reason);
    an untagged file is linear, the grey levels as they are."""
    assert transfer.UNTAGGED == "linear"
    codes = {1: "bt709", 12: "bt709", 16: "pq", 17: "2.6", 18: "hlg", 8: "linear", 2: "",
             9: "", 10: ""}  # fmt: skip
    for code, name in codes.items():
        assert transfer.from_container(code) == name, code
    assert "log" in transfer.container_note(9) and "log" in transfer.container_note(10)
    assert transfer.container_note(1) == "" and transfer.container_note(None) == ""
    assert transfer.resolve_transfer("auto", "", "full") == ("linear:full", "default (untagged)")


def _ffmpeg(path, *args, size="64x48") -> None:
    import imageio_ffmpeg

    subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "lavfi", "-i",
         f"color=gray:s={size}:d=0.05", *args, str(path)],
        check=True,
    )  # fmt: skip


def test_bitstream_tags_are_read(tmp_path):
    """Tags written into the bitstream by the encoder (x264 / x265 VUI; this ffmpeg
    ignores ``-color_trc`` as an output option), also in raw elementary streams (no
    container to carry them), reach ``probe``; MJPEG (yuvj420p) is full range, untagged."""
    x264 = ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-x264-params"]
    x265 = ["-c:v", "libx265", "-x265-params"]
    cases = {
        "h264_709.mp4": (x264 + ["transfer=bt709:colorprim=bt709:colormatrix=bt709"],
                         ("bt709", "limited", 1)),
        "h264_709.h264": (x264 + ["transfer=bt709"], ("bt709", "limited", 1)),
        "h264_full.mp4": (x264 + ["transfer=bt709:fullrange=on"], ("bt709", "full", 1)),
        "h264_601.mp4": (x264 + ["transfer=smpte170m"], ("bt709", "limited", 6)),
        "hevc_pq.mp4": (["-pix_fmt", "yuv420p10le"] + x265
                        + ["log-level=error:transfer=smpte2084:colorprim=bt2020:colormatrix=bt2020nc"],
                        ("pq", "limited", 16)),
        "hevc_pq.hevc": (["-pix_fmt", "yuv420p"] + x265 + ["log-level=error:transfer=smpte2084"],
                         ("pq", "limited", 16)),
        "hevc_hlg.mp4": (["-pix_fmt", "yuv420p"] + x265 + ["log-level=error:transfer=arib-std-b67"],
                         ("hlg", "limited", 18)),
        "hevc_log.mp4": (["-pix_fmt", "yuv420p"] + x265 + ["log-level=error:transfer=log100"],
                         ("", "limited", 9)),
        "mjpeg.avi": (["-c:v", "mjpeg", "-pix_fmt", "yuvj420p"], ("", "full", 2)),
    }  # fmt: skip
    for name, (args, want) in cases.items():
        _ffmpeg(tmp_path / name, *args)
        info = video.probe(tmp_path / name)
        assert (info.transfer, info.code_range, info.color_trc) == want, name
    rec = segment._transfer_record("auto", "config", video.probe(tmp_path / "hevc_pq.mp4"))
    assert (rec["used"], rec["source"], rec["declared"]) == ("pq:limited", "tag", "pq")
    rec = segment._transfer_record("auto", "config", video.probe(tmp_path / "hevc_log.mp4"))
    assert rec["used"] == "linear:limited" and rec["source"] == "default (untagged)"
    assert rec["declared"].startswith("log 100:1") and "not modelled" in rec["declared"]
    rec = segment._transfer_record("auto", "config", video.probe(tmp_path / "mjpeg.avi"))
    assert (rec["used"], rec["declared"]) == ("linear:full", "untagged")
    # a lab's re-exported phone movie: the sheet's (or config's) bt709 wins over untagged
    rec = segment._transfer_record("bt709", "sample sheet", video.probe(tmp_path / "mjpeg.avi"))
    assert (rec["used"], rec["source"]) == ("bt709:full", "sample sheet")


def _clip(path, trc: str | None, full: bool = False) -> None:
    import imageio_ffmpeg

    params = [f"color_trc={trc}"] if trc else []
    if full:
        params.append("range=pc")
    vf = ["-vf", "setparams=" + ":".join(params)] if params else []
    subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "lavfi", "-i",
         "color=gray:s=64x48:d=0.08", *vf, "-c:v", "libx264", "-pix_fmt", "yuv420p",
         str(path)],
        check=True,
    )  # fmt: skip


def test_container_tag_is_read_and_resolved(tmp_path):
    """ffmpeg's tags (``setparams``: this ffmpeg ignores ``-color_trc`` as an output
    option) reach the probe; ``auto`` takes them, else the untagged default."""
    cases = {"bt709": ("bt709", "limited"), "linear": ("linear", "limited"),
             "iec61966-2-1": ("srgb", "limited"), "arib-std-b67": ("hlg", "limited"),
             None: ("", "limited")}  # fmt: skip
    for trc, (name, rng) in cases.items():
        path = tmp_path / f"c_{trc}.mp4"
        _clip(path, trc)
        info = video.probe(path)
        assert (info.transfer, info.code_range) == (name, rng), trc
    _clip(tmp_path / "full.mp4", "linear", full=True)
    info = video.probe(tmp_path / "full.mp4")
    assert (info.transfer, info.code_range) == ("linear", "full")
    assert transfer.resolve_transfer("auto", "linear", "full") == ("linear:full", "tag")
    assert transfer.resolve_transfer("auto", "", "limited") == (
        "linear:limited", "default (untagged)")  # fmt: skip
    assert transfer.resolve_transfer("2.2", "bt709", "limited") == ("2.2:limited", "setting")
    info = video.probe(tmp_path / "c_bt709.mp4")
    rec = segment._transfer_record("auto", "config", info)
    assert rec["used"] == "bt709:limited" and rec["source"] == "tag"
    rec = segment._transfer_record("linear", "sample sheet", info)
    assert rec["used"] == "linear:limited" and rec["source"] == "sample sheet"
    assert math.isfinite(float(rec["color_trc"]))
