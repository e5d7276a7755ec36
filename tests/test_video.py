"""Movie reading: metadata, frame streams, rotation, and failure as a value-like error.

Ground truth is what we write: small movies encoded with PyAV (libx264) from known
frames, frame folders written with OpenCV, and damaged copies of them.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import av
import cv2
import imageio_ffmpeg
import numpy as np
import pytest

from cavrheo import video

HEIGHT, WIDTH, N_FRAMES = 48, 64, 24


def _pattern(index: int) -> np.ndarray:
    """A frame with a bright top-left block (orientation) and a moving bar (order)."""
    img = np.full((HEIGHT, WIDTH), 60, np.uint8)
    img[:8, :16] = 220
    img[20:28, (2 * index) % WIDTH] = 180
    return img


def _write_movie(path: Path, *, n_frames: int = N_FRAMES, faststart: bool = False) -> Path:
    options = {"movflags": "faststart"} if faststart else {}
    with av.open(str(path), "w", options=options) as out:
        stream = out.add_stream("libx264", rate=240)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        stream.options = {"crf": "10", "preset": "ultrafast"}
        for i in range(n_frames):
            frame = av.VideoFrame.from_ndarray(_pattern(i), format="gray")
            out.mux(stream.encode(frame))
        out.mux(stream.encode())
    return path


@pytest.fixture(scope="module")
def movie(tmp_path_factory) -> Path:
    return _write_movie(tmp_path_factory.mktemp("mov") / "clip.mp4")


def test_probe_reports_size_count_codec_and_fps_override(movie):
    info = video.probe(movie, fps=239.0)
    assert (info.width, info.height) == (WIDTH, HEIGHT)
    assert info.n_frames_reported == N_FRAMES
    assert info.codec == "h264"
    assert info.fps_container == pytest.approx(240.0)
    assert info.fps == 239.0  # the capture rate given wins over the container's
    assert info.rotation_deg == 0


def test_iter_frames_streams_every_frame_in_order(movie):
    frames = list(video.iter_frames(movie))
    assert len(frames) == N_FRAMES
    for i, frame in enumerate(frames):
        assert frame.shape == (HEIGHT, WIDTH) and frame.dtype == np.uint8
        # Luma is stored limited-range (16..235): 60 -> ~67, 180 -> ~171 (x 219/255 + 16).
        bar_col = int(np.argmax(frame[24, :].astype(int)))
        assert bar_col == (2 * i) % WIDTH
    # The same frames through OpenCV (full-range BGR -> gray) keep the same structure.
    other = list(video.iter_frames(movie, backend="cv2"))
    assert len(other) == N_FRAMES
    assert np.corrcoef(other[5].ravel(), frames[5].ravel())[0, 1] > 0.99


def test_rotation_metadata_applied_like_ffmpeg(movie, tmp_path):
    rotated = tmp_path / "rot90.mov"
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    cmd = [ffmpeg, "-loglevel", "error", "-y", "-display_rotation", "90", "-i", str(movie)]
    subprocess.run([*cmd, "-c", "copy", str(rotated)], check=True)
    info = video.probe(rotated)
    assert info.rotation_deg == 90
    assert (info.width, info.height) == (HEIGHT, WIDTH)
    # ffmpeg's own autorotation is the reference: the bright block ends bottom-left.
    ref = tmp_path / "ref.pgm"
    subprocess.run([ffmpeg, "-loglevel", "error", "-y", "-i", str(rotated), "-frames:v", "1",
                    "-pix_fmt", "gray", str(ref)], check=True)  # fmt: skip
    expected = cv2.imread(str(ref), cv2.IMREAD_GRAYSCALE)
    for backend in video.BACKENDS:
        first = next(iter(video.iter_frames(rotated, backend=backend)))
        assert first.shape == expected.shape
        # Compare where the bright block is, not grey levels (range conventions differ).
        assert np.array_equal(first > 140, expected > 140)


def test_rotation_by_opencv_is_numpys_rot90():
    """The frames are rotated by OpenCV (faster): the same pixels as np.rot90, gray and
    RGB, every quarter turn, also from a view with a row stride."""
    rng = np.random.default_rng(2)
    gray = rng.integers(0, 256, (7, 12), dtype=np.uint8)
    rgb = rng.integers(0, 256, (7, 12, 3), dtype=np.uint8)
    view = rng.integers(0, 256, (7, 16), dtype=np.uint8)[:, :12]
    for image in (gray, rgb, view):
        for deg in (0, 90, 180, 270, 450):
            got = video._rotate(image, deg)
            assert np.array_equal(got, np.rot90(image, k=(deg // 90) % 4))
            assert got.flags.c_contiguous or deg % 360 == 0


def test_folder_of_frames_sorted_naturally_and_16_bit_scaled(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in (1, 2, 10):  # "f10" must come after "f2"
        img = np.full((20, 30), 1000 * i, np.uint16)
        cv2.imwrite(str(folder / f"f{i}.tif"), img)
    (folder / "notes.txt").write_text("not a frame")
    frames = list(video.iter_frames(folder))
    # The movie's maximum (10000) needs 14 bits: one scale, 255 / (2**14 - 1), for all.
    assert [int(f[0, 0]) for f in frames] == [round(1000 * i * 255 / 16383) for i in (1, 2, 10)]
    info = video.probe(folder, fps=240.0)
    assert (info.n_frames_reported, info.width, info.height, info.codec) == (3, 30, 20, "frames")


def test_truncated_movie_raises_after_its_last_frame(tmp_path):
    full = _write_movie(tmp_path / "full.mp4", n_frames=60, faststart=True)
    cut = tmp_path / "cut.mp4"
    data = full.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    assert video.probe(cut).n_frames_reported == 60  # opens cleanly, claims all frames
    n_seen = 0
    with pytest.raises(video.MovieError) as err:
        for _ in video.iter_frames(cut):
            n_seen += 1
    assert 0 < err.value.frame_reached == n_seen < 60
    assert "cut.mp4" in str(err.value) and "truncated" in str(err.value)


@pytest.mark.parametrize("content", [b"", b"\x00junk" * 500])
def test_empty_or_undecodable_file_is_a_movie_error(tmp_path, content):
    bad = tmp_path / "bad.mov"
    bad.write_bytes(content)
    with pytest.raises(video.MovieError) as err:
        video.probe(bad)
    assert err.value.frame_reached == 0 and err.value.path == str(bad)
    with pytest.raises(video.MovieError):
        list(video.iter_frames(bad))


def test_missing_path_and_bad_arguments(tmp_path, movie):
    with pytest.raises(video.MovieError, match="does not exist"):
        video.iter_frames(tmp_path / "nope.mp4")
    with pytest.raises(ValueError, match="threads"):
        video.iter_frames(movie, threads="MANY")
    with pytest.raises(ValueError, match="backend"):
        video.iter_frames(movie, backend="gstreamer")
    with pytest.raises(ValueError, match="fps"):
        video.probe(movie, fps=0.0)
    with pytest.raises(video.MovieError, match="no .tif"):
        (tmp_path / "empty_dir").mkdir()
        video.probe(tmp_path / "empty_dir")


@pytest.mark.parametrize(
    ("codec", "decoder", "suffix", "pix_fmt"),
    [("mjpeg", "mjpeg", ".avi", "yuvj420p"), ("libx265", "hevc", ".mov", "yuv420p")],
)
def test_other_codecs_and_containers(tmp_path, codec, decoder, suffix, pix_fmt):
    """MJPEG (full-range luma) in AVI and HEVC in QuickTime stream like H.264."""
    path = tmp_path / f"clip{suffix}"
    with av.open(str(path), "w") as out:
        stream = out.add_stream(codec, rate=240)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, pix_fmt
        if codec == "libx265":
            stream.options = {"x265-params": "log-level=error"}
        for i in range(10):
            img = np.full((HEIGHT, WIDTH), 100 + 5 * i, np.uint8)
            out.mux(stream.encode(av.VideoFrame.from_ndarray(img, format="gray")))
        out.mux(stream.encode())
    info = video.probe(path)
    assert info.n_frames_reported == 10 and info.codec == decoder
    levels = [int(f[20, 20]) for f in video.iter_frames(path)]
    assert len(levels) == 10
    assert np.all(np.diff(levels) > 0)  # order kept, grey levels increasing as written


def test_prefetch_thread_gives_the_same_frames_and_errors(movie, tmp_path):
    plain = list(video.iter_frames(movie))
    ahead = list(video.iter_frames(movie, prefetch=3))
    assert len(ahead) == len(plain)
    assert all(np.array_equal(a, b) for a, b in zip(ahead, plain, strict=True))
    # Stopping early must not leave the decoding thread blocked on a full buffer.
    stream = video.iter_frames(movie, prefetch=2)
    next(stream)
    stream.close()
    # A truncation found by the decoding thread is raised in the consumer, after the
    # frames that were decoded.
    full = _write_movie(tmp_path / "full.mp4", n_frames=60, faststart=True)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.6)])
    seen = 0
    with pytest.raises(video.MovieError, match="truncated"):
        for _ in video.iter_frames(cut, prefetch=4):
            seen += 1
    assert seen > 0
    with pytest.raises(ValueError, match="prefetch"):
        video.iter_frames(movie, prefetch=-1)
    assert video.is_prefetched(video.iter_frames(movie, prefetch=2))
    assert not video.is_prefetched(video.iter_frames(movie))
    # The decoder's thread count changes nothing in the frames.
    two = list(video.iter_frames(movie, thread_count=2))
    assert all(np.array_equal(a, b) for a, b in zip(two, plain, strict=True))
    with pytest.raises(ValueError, match="thread_count"):
        video.iter_frames(movie, thread_count=-1)


def test_folder_of_4k_frames_is_measured(tmp_path):
    """A folder of 3840x2160 frames (a scientific camera's export) streams and segments:
    the disk's radius comes back within 1 %."""
    from cavrheo.segment import segment_movie

    rng = np.random.default_rng(1)
    height, width = 2160, 3840
    radii_px = [0, 0, 120, 180, 240, 300]
    for index, radius in enumerate(radii_px):
        image = np.full((height, width), 190.0, np.float32) + rng.normal(0, 3, (height, width))
        if radius:
            mask = np.zeros((height, width), np.uint8)
            centre = (width // 2 * 8, height // 2 * 8)
            cv2.circle(mask, centre, radius * 8, 255, -1, lineType=cv2.LINE_AA, shift=3)
            image -= mask.astype(np.float32) / 255 * 120
        cv2.imwrite(str(tmp_path / f"f{index:03d}.png"), np.clip(image, 0, 255).astype(np.uint8))
    info = video.probe(tmp_path, fps=240.0)
    assert (info.width, info.height, info.n_frames_reported) == (3840, 2160, 6)
    result = segment_movie(video.iter_frames(tmp_path), fps=240.0, um_per_px=10.0, n_qc_frames=1)
    assert result.ok, result.reason
    detected = result.frames[result.frames["detected"] == 1]
    assert list(detected["frame"]) == [2, 3, 4, 5]
    expected_mm = np.array(radii_px[2:]) * 10.0 / 1000.0
    np.testing.assert_allclose(detected["r_eff_mm"], expected_mm, rtol=0.01)


def _disk_frames_12bit(folder, radii_px, *, height=360, width=480, peak=4095):
    """Frames of a dark disk on a light background, 12-bit values in 16-bit TIFFs."""
    rng = np.random.default_rng(3)
    for index, radius in enumerate(radii_px):
        image = np.full((height, width), 0.75 * peak) + rng.normal(0, 0.012 * peak, (height, width))
        if radius:
            mask = np.zeros((height, width), np.uint8)
            cv2.circle(mask, (width // 2 * 8, height // 2 * 8), radius * 8, 255, -1,
                       lineType=cv2.LINE_AA, shift=3)  # fmt: skip
            image -= mask.astype(np.float64) / 255 * 0.47 * peak
        cv2.imwrite(str(folder / f"f{index:03d}.tif"), np.clip(image, 0, peak).astype(np.uint16))


def test_12_bit_frames_in_16_bit_tiffs_use_their_bit_depth(tmp_path):
    """A 12-bit camera's 16-bit TIFFs (values 0..4095): scaled by 4095, not 65535 (which
    left 16 grey levels), so the radii come back within 1 %."""
    from cavrheo.segment import segment_movie

    radii_px = [0, 0, 60, 90, 120, 150]  # cv2's anti-aliased disks are ~0.5 px large
    _disk_frames_12bit(tmp_path, radii_px)
    frames = list(video.iter_frames(tmp_path))
    assert frames[0].dtype == np.uint8 and 180 < np.median(frames[0]) < 200  # 0.75 of 255
    result = segment_movie(iter(frames), fps=240.0, um_per_px=10.0, n_qc_frames=1)
    assert result.ok, result.reason
    detected = result.frames[result.frames["detected"] == 1]
    assert list(detected["frame"]) == [2, 3, 4, 5]
    np.testing.assert_allclose(detected["r_eff_mm"], np.array(radii_px[2:]) * 1e-2, rtol=0.01)


def test_bit_depth_from_tiff_tags_else_from_the_movie_maximum(tmp_path):
    from PIL import Image

    image = np.full((16, 16), 1000, np.uint16)  # a dim 12-bit frame: its tag says 4095
    Image.fromarray(image).save(tmp_path / "a.tif", tiffinfo={281: 4095})
    assert video._folder_full_scale([tmp_path / "a.tif"]) == 4095.0
    cv2.imwrite(str(tmp_path / "b.tif"), image)  # no tag: 1000 needs 10 bits
    cv2.imwrite(str(tmp_path / "c.tif"), image * 3)  # 3000: the folder needs 12 bits
    assert video._folder_full_scale([tmp_path / "b.tif"]) == 1023.0
    assert video._folder_full_scale([tmp_path / "b.tif", tmp_path / "c.tif"]) == 4095.0
    cv2.imwrite(str(tmp_path / "d.tif"), image * 60)  # 60000: the full 16 bits
    assert video._folder_full_scale([tmp_path / "b.tif", tmp_path / "d.tif"]) == 65535.0
    cv2.imwrite(str(tmp_path / "e.png"), image.astype(np.uint8))
    assert video._folder_full_scale([tmp_path / "e.png"]) is None  # 8-bit: as stored
