"""Streaming movie reader: metadata, frames, truncation detection.

A *movie* is a video file (``.mov``, ``.mp4``, ``.avi``, ``.mkv``; H.264, HEVC, MJPEG or
anything else FFmpeg decodes) or a folder of ``.tif``/``.tiff``/``.png`` frames. Frames
are streamed one at a time; nothing here holds a whole movie in memory.

Conventions
-----------
- Decoder: PyAV (FFmpeg) with ``thread_type="AUTO"`` (frame + slice threading), chosen by
  measurement (``benchmarks/bench_vision_decode.py``, 1080p phone-bitrate clips): it
  decodes H.264 1.45x and HEVC 1.2x faster than OpenCV's ``VideoCapture`` on the same
  files (wall and CPU time) and, unlike it, exposes the display matrix and the exact
  frame count. ``backend="cv2"`` is kept only so that this can be re-measured.
- Gray frames are the decoded luma plane (8-bit ``Y'``) as stored, copied out of the
  decoder without a colour conversion (``to_ndarray(format="gray")`` costs about 20 % of
  the decode time at 1080p). Limited-range sources (Y' in 16..235) are *not* expanded to
  0..255: the segmentation works on ratios to a background model and on half levels
  between two local intensities, which a locally affine change of the grey scale leaves
  in place. Sources that are not 8-bit planar YUV (RGB, 10-bit HEVC) go through FFmpeg's
  converter to 8-bit gray.
- Rotation: the display-matrix rotation is applied to every frame (counter-clockwise, as
  ``ffmpeg`` does by default), whatever the backend, so ``width``/``height`` of
  :class:`MovieInfo` are those of the frames :func:`iter_frames` yields.
- Time: capture slot / capture fps. :func:`iter_frames` records each decoded frame's
  presentation stamp (PTS) in a :class:`FrameClock` while decoding (no second pass);
  :func:`capture_slots` places the frames on the movie's own frame grid (the nominal
  stamp step measured from the stamps), so a dropped frame (a phone under thermal load)
  leaves an empty slot instead of shifting every later frame a frame early. The capture
  fps (sample sheet, else config) sets the scale and wins over the container's rate
  (QuickTime's time base of 600 reports 239.8 fps for a 240 fps capture; a slow-motion
  file stores 240 fps frames at 30 fps). Stamps that cannot be trusted (missing, not
  increasing, off the grid) give slot = frame index, and the record says why.
- Failure: an empty, undecodable or truncated movie raises :class:`MovieError` naming the
  file and the frame reached. Truncation is detected after the last frame: a truncated
  ``.MOV`` opens cleanly, reports its full frame count, then stops early.
"""

from __future__ import annotations

import queue
import re
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from cavrheo.transfer import from_container

FRAME_SUFFIXES = (".tif", ".tiff", ".png")
THREAD_TYPES = ("AUTO", "FRAME", "SLICE", "NONE")
BACKENDS = ("pyav", "cv2")


class MovieError(Exception):
    """A movie that cannot be read to its end.

    Parameters
    ----------
    path : str
        The movie file or frame folder.
    frame_reached : int
        Number of frames decoded before the failure (0: nothing decodable).
    message : str
        What went wrong.
    """

    def __init__(self, path: str | Path, frame_reached: int, message: str) -> None:
        self.path = str(path)
        self.frame_reached = int(frame_reached)
        self.message = message
        super().__init__(f"{self.path}: {message} (frames decoded: {self.frame_reached})")


@dataclass(frozen=True)
class MovieInfo:
    """Metadata of one movie.

    Attributes
    ----------
    path : str
        File or folder.
    width, height : int
        Frame size in pixels after the rotation metadata is applied.
    n_frames_reported : int
        Frame count the container reports (for a folder: the number of frame files);
        estimated from duration x rate when the container has no count; 0 if unknown.
    fps_container : float
        Frame rate the container reports (frames/s); NaN for a folder.
    fps : float
        Capture frame rate used for time (frames/s): the ``fps`` argument of
        :func:`probe` if given, else ``fps_container``.
    rotation_deg : int
        Counter-clockwise display rotation applied to the frames (0, 90, 180, 270).
    codec : str
        Decoder name (``h264``, ``hevc``, ``mjpeg``, ...) or ``"frames"`` for a folder.
    transfer : str
        The transfer curve the container declares (its ``color_trc``), as a
        :func:`cavrheo.transfer.parse_transfer` name (``bt709``, ``linear``, ...); ``""``
        when untagged (a folder of frames) or not modelled.
    code_range : str
        ``limited`` (video Y' 16..235) or ``full`` (``color_range`` JPEG, a ``yuvj`` or
        gray format, a folder of frames).
    color_trc : int
        FFmpeg's transfer code of the stream (2: unspecified; -1 for a folder).
    """

    path: str
    width: int
    height: int
    n_frames_reported: int
    fps_container: float
    fps: float
    rotation_deg: int
    codec: str
    transfer: str = ""
    code_range: str = "limited"
    color_trc: int = 2


@dataclass
class FrameClock:
    """The presentation stamps of the frames :func:`iter_frames` yields, filled while
    decoding (pass one as ``iter_frames(..., clock=)``).

    Attributes
    ----------
    pts : list of int or None
        Frame i's stamp in ``time_base`` ticks (None where the container gives none), in
        the order the frames are yielded.
    time_base : Fraction or None
        Seconds per tick of the video stream; None for a folder of frames or the ``cv2``
        backend (no stamps).
    """

    pts: list = field(default_factory=list)
    time_base: Fraction | None = None

    def slots(self, n_frames: int | None = None) -> CaptureClock:
        """:func:`capture_slots` of the stamps of the first ``n_frames`` frames."""
        stamps = self.pts if n_frames is None else self.pts[:n_frames]
        if n_frames is not None and len(stamps) < n_frames:
            return _index_clock(n_frames, f"stamps for {len(stamps)} of {n_frames} frames")
        if self.time_base is None:
            return _index_clock(len(stamps), "no stamps (frame folder or cv2 backend)")
        return capture_slots(stamps, self.time_base)


@dataclass(frozen=True)
class CaptureClock:
    """Frames placed on the capture grid (:func:`capture_slots`).

    Attributes
    ----------
    slots : ndarray of int
        Capture slot of each frame (slot 0 = the first frame); ``time_s = slot / fps``.
    source : str
        ``pts`` (slots from the stamps) or ``index`` (slot = frame index).
    reason : str
        Why the stamps were not used (``""`` with ``pts``).
    step_s : float
        The nominal stamp step measured (s; the container's frame interval: 1/30 s for a
        slow-motion file stored at 30 fps); NaN with ``index``.
    """

    slots: np.ndarray
    source: str
    reason: str = ""
    step_s: float = float("nan")

    @property
    def n_missing_slots(self) -> int:
        """Slots between the first and last frame that hold no frame (dropped frames)."""
        s = self.slots
        return int(s[-1] - s[0] + 1 - s.size) if s.size else 0

    @property
    def largest_gap_slots(self) -> int:
        """The longest run of empty slots between two frames (0: none dropped)."""
        return int(np.max(np.diff(self.slots)) - 1) if self.slots.size > 1 else 0

    def record(self) -> dict:
        """The side-JSON record (``clock``)."""
        return {"source": self.source, "reason": self.reason, "n_slots":
                int(self.slots[-1] + 1) if self.slots.size else 0,
                "n_missing_slots": self.n_missing_slots,
                "largest_gap_slots": self.largest_gap_slots, "step_s": self.step_s}  # fmt: skip


def _index_clock(n: int, reason: str) -> CaptureClock:
    return CaptureClock(np.arange(n, dtype=np.int64), "index", reason)


# Frames over which the stamps' lattice offset is averaged when the next frame is placed
# (capture_slots): long enough to average a jitter of a few tenths of a frame down to a
# few hundredths, short enough to follow a drifting muxer clock.
_OFFSET_FRAMES = 16


def capture_slots(pts: Sequence[int | None], time_base: Fraction | float) -> CaptureClock:
    """Place decoded frames on the capture grid from their presentation stamps.

    The nominal step d (ticks per capture frame) is measured from the stamps: the median
    of the two-frame steps, halved (robust to dropped frames, and exact for QuickTime's
    600 time base at 240 fps, whose steps alternate 2 and 3 ticks), then refined by least
    squares of stamp against slot. Frames are placed in order: slot_i = round((pts_i - b)
    / d), b the lattice offset over the last frames placed, and at least one slot after
    the previous frame. The slots are accepted when every stamp lies within half a step
    of its slot on the fitted line: a jitter of up to +-0.3 frame passes, and so does a
    coarse time base whose rounded stamps stay within half a step (240 fps in ticks of
    1/600 s: 0.2 step); a stamp half a step off cannot be placed. Otherwise, and when a
    stamp is missing, the stamps do not increase, or a frame lasts under 2 ticks and not a
    whole number of them (480 fps in 1/600 s), slot = frame index, with the reason.

    Parameters
    ----------
    pts : sequence of int or None
        Stamps of the frames in display order (ticks).
    time_base : Fraction or float
        Seconds per tick.

    Returns
    -------
    CaptureClock
    """
    n = len(pts)
    if n < 3:
        return _index_clock(n, f"{n} frames: too few stamps to measure a frame step")
    missing = [i for i, p in enumerate(pts) if p is None]
    if missing:
        return _index_clock(n, f"{len(missing)} frames without a stamp (first: frame {missing[0]})")
    x = np.asarray(pts, dtype=np.float64)
    x -= x[0]
    steps = np.diff(x)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        what = "repeats" if steps[bad[0]] == 0 else "goes back from"
        return _index_clock(n, f"stamps not increasing: frame {i}'s stamp {what} frame {i - 1}'s")
    # Two-frame steps: 2 and 3 ticks alternating (QuickTime 600 at 240 fps) sum to 5;
    # then the mean of those without a drop (a drop's pair is 3 steps long: with drops the
    # median of jittered pairs lies above 2 steps).
    pairs = x[2:] - x[:-2]
    d = float(np.median(pairs)) / 2.0
    clean = pairs[pairs < 2.75 * d]
    d = float(np.mean(clean)) / 2.0 if clean.size else d
    if d < 2.0 and abs(d - round(d)) > 0.01:
        # under 2 ticks a frame, off a whole number: a rounded stamp can be a slot off
        # (480 fps in 1/600 s ticks: 1.25 ticks), which no grid shows
        return _index_clock(n, f"time base too coarse: {d:.3g} ticks per frame")
    if np.all(steps == steps[0]):  # evenly stamped: nothing to place
        slots = np.arange(n, dtype=np.int64)
    else:
        # placed with the estimate, then with the step fitted to those slots
        slots = _place(x, _slope(_place(x, d), x))
    d_fit, b_fit = np.polyfit(slots.astype(np.float64), x, 1)
    n_gaps = int(np.count_nonzero(np.diff(slots) > 1))
    if 2 * n_gaps > n - 1:  # a grid of half steps fits any stamps: not the frame grid
        return _index_clock(n, f"stamps do not resolve a frame step: {n_gaps} of {n - 1} "
                               f"steps would skip a slot (step {d_fit:.3g} ticks)")  # fmt: skip
    off = np.abs(x - (b_fit + d_fit * slots)) / d_fit
    if off.max() >= 0.5:
        i = int(np.argmax(off))
        return _index_clock(n, f"frame {i}'s stamp lies {off[i]:.2f} of a frame step off "
                               "the capture grid (>= 0.5: its slot is ambiguous)")  # fmt: skip
    return CaptureClock(slots, "pts", "", float(d_fit * float(time_base)))


def _slope(slots: np.ndarray, x: np.ndarray) -> float:
    return float(np.polyfit(slots.astype(np.float64), x, 1)[0])


def _place(x: np.ndarray, d: float) -> np.ndarray:
    """Slots of stamps ``x`` (ticks from the first) for a step ``d``: each frame rounded on
    the lattice through the last frames placed (their mean offset), at least one slot
    after the previous frame."""
    k = _OFFSET_FRAMES
    slots = np.zeros(x.size, dtype=np.int64)
    total = 0.0  # sum of x_j - d s_j over the window lo..i-1 (frame 0: 0)
    resid = np.zeros(x.size)
    for i in range(1, x.size):
        b = total / (i - max(0, i - k))
        s = max(int(round((x[i] - b) / d)), int(slots[i - 1]) + 1)
        slots[i], resid[i] = s, x[i] - d * s
        total += resid[i]
        if i >= k:
            total -= resid[i - k]
    return slots


def _natural_key(name: str) -> list:
    """Sort key that orders ``f2.png`` before ``f10.png``."""
    return [int(tok) if tok.isdigit() else tok.lower() for tok in re.split(r"(\d+)", name)]


def _frame_files(folder: Path) -> list[Path]:
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in FRAME_SUFFIXES]
    return sorted(files, key=lambda p: _natural_key(p.name))


# np.rot90(image, k) for k = 1, 2, 3 (counter-clockwise), as OpenCV's rotations: the same
# pixels, 5-10x faster than copying numpy's rotated view (1080p gray 1.8 -> 0.3 ms).
_CV_ROTATIONS = {1: cv2.ROTATE_90_COUNTERCLOCKWISE, 2: cv2.ROTATE_180, 3: cv2.ROTATE_90_CLOCKWISE}


def _rotate(image: np.ndarray, rotation_deg: int) -> np.ndarray:
    k = (rotation_deg // 90) % 4
    return cv2.rotate(image, _CV_ROTATIONS[k]) if k else image


def _normalise_rotation(angle: float | int | None) -> int:
    """Display-matrix angle (degrees, CCW, any sign) to one of 0/90/180/270."""
    if angle is None or not np.isfinite(angle):
        return 0
    return int(round(float(angle) / 90.0)) * 90 % 360


def _read_image(path: Path, *, gray: bool, full_scale: float | None = None) -> np.ndarray:
    """One frame file as 8-bit gray (or RGB).

    Frames of more than 8 bits are scaled so that ``full_scale`` (the folder's white,
    :func:`_folder_full_scale`) becomes 255; without it, the pixel type's maximum.
    """
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError("not a readable image")
    if image.dtype != np.uint8:
        if not np.issubdtype(image.dtype, np.integer):
            raise ValueError(f"unsupported pixel type {image.dtype}")
        top = float(full_scale or np.iinfo(image.dtype).max)
        image = np.clip(image.astype(np.float64) * (255.0 / top), 0, 255).round()
        image = image.astype(np.uint8)
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = image[:, :, :3]
        code = cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB
        image = cv2.cvtColor(image, code)
    elif not gray:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    return image


def _tagged_maximum(path: Path) -> int | None:
    """The largest value a TIFF says its samples take (MaxSampleValue, SMaxSampleValue, or
    a BitsPerSample below the container's), or None when it says nothing useful."""
    if path.suffix.lower() not in (".tif", ".tiff"):
        return None
    from PIL import Image

    try:
        with Image.open(path) as image:
            tags = dict(getattr(image, "tag_v2", {}) or {})
    except (OSError, ValueError):
        return None

    def first(value):
        return value[0] if isinstance(value, tuple | list) and value else value

    for tag in (281, 341):  # MaxSampleValue, SMaxSampleValue
        value = first(tags.get(tag))
        if isinstance(value, int | float) and 255 < value < 65535:
            return int(value)
    bits = first(tags.get(258))  # BitsPerSample
    if isinstance(bits, int) and 8 < bits < 16:
        return 2**bits - 1
    return None


def _folder_full_scale(files: list[Path]) -> float | None:
    """The white level of a folder of frames with more than 8 bits, else None.

    A 12-bit camera stores its frames in 16-bit files with values 0..4095: scaled by the
    16-bit range they would use 16 grey levels. The bit depth comes from the first file's
    TIFF tags where they state it, else from the movie's own maximum over all frames
    (the smallest depth of 9..16 bits that holds it). One scale serves every frame, so
    the frames keep their relative levels.
    """
    first = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
    if first is None or first.dtype == np.uint8 or not np.issubdtype(first.dtype, np.integer):
        return None
    container = np.iinfo(first.dtype).max
    tagged = _tagged_maximum(files[0])
    if tagged is not None:
        return float(tagged)
    peak = 0
    for file in files:
        image = first if file == files[0] else cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
        if image is None or image.dtype != first.dtype:
            continue  # reported when the frame is read
        peak = max(peak, int(image.max()))
        if peak > container // 2:
            return float(container)  # the full depth is used
    bits = max(8, int(peak).bit_length())
    return float(2**bits - 1)


def _open_container(path: Path) -> av.container.InputContainer:
    try:
        container = av.open(str(path), mode="r")
    except (av.error.FFmpegError, OSError) as err:
        raise MovieError(path, 0, f"cannot open movie: {err}") from err
    if not container.streams.video:
        container.close()
        raise MovieError(path, 0, "no video stream")
    return container


def _reported_frames(stream: av.video.stream.VideoStream) -> tuple[int, bool]:
    """(frame count, exact?) of a stream; estimated from duration x rate if not stored."""
    if stream.frames and stream.frames > 0:
        return int(stream.frames), True
    rate = stream.average_rate or stream.guessed_rate
    if stream.duration and stream.time_base and rate:
        return int(round(float(stream.duration * stream.time_base * rate))), False
    return 0, False


def _check_path(path: str | Path) -> Path:
    path = Path(path)
    if not path.exists():
        raise MovieError(path, 0, "file or folder does not exist")
    if path.is_file() and path.stat().st_size == 0:
        raise MovieError(path, 0, "empty file (0 bytes)")
    return path


def probe(path: str | Path, *, fps: float | None = None) -> MovieInfo:
    """Read a movie's metadata (and decode its first frame to prove it is decodable).

    Parameters
    ----------
    path : str or Path
        Movie file or folder of ``.tif``/``.png`` frames.
    fps : float, optional
        Capture frame rate (frames/s) from the sample sheet or config; overrides the
        container's rate in ``MovieInfo.fps``.

    Returns
    -------
    MovieInfo

    Raises
    ------
    MovieError
        Missing, empty or undecodable movie, or a folder without frames.
    ValueError
        ``fps`` given but not a positive finite number.
    """
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive finite number, got {fps!r}")
    path = _check_path(path)
    if path.is_dir():
        files = _frame_files(path)
        if not files:
            raise MovieError(path, 0, f"folder holds no {'/'.join(FRAME_SUFFIXES)} frames")
        try:
            first = _read_image(files[0], gray=True)
        except ValueError as err:
            raise MovieError(path, 0, f"{files[0].name}: {err}") from err
        return MovieInfo(
            path=str(path),
            width=first.shape[1],
            height=first.shape[0],
            n_frames_reported=len(files),
            fps_container=float("nan"),
            fps=float(fps) if fps is not None else float("nan"),
            rotation_deg=0,
            codec="frames",
            code_range="full",
            color_trc=-1,
        )
    container = _open_container(path)
    try:
        stream = container.streams.video[0]
        n_reported, _ = _reported_frames(stream)
        rate = stream.average_rate or stream.guessed_rate or Fraction(0)
        try:
            first = next(container.decode(stream), None)
        except av.error.FFmpegError as err:
            raise MovieError(path, 0, f"first frame undecodable: {err}") from err
        if first is None:
            raise MovieError(path, 0, "no decodable frame")
        rotation = _normalise_rotation(first.rotation)
        width, height = first.width, first.height
        if rotation in (90, 270):
            width, height = height, width
        fps_container = float(rate)
        # The stream's tags, else the first frame's (2, 0: unspecified).
        trc = _int_or(stream.codec_context.color_trc, 2)
        trc = trc if trc != 2 else _int_or(getattr(first, "color_trc", None), 2)
        rng = _int_or(stream.codec_context.color_range, 0)
        rng = rng if rng != 0 else _int_or(getattr(first, "color_range", None), 0)
        full_format = first.format.name.startswith(("yuvj", "gray"))
        return MovieInfo(
            path=str(path),
            width=int(width),
            height=int(height),
            n_frames_reported=n_reported,
            fps_container=fps_container,
            fps=float(fps) if fps is not None else fps_container,
            rotation_deg=rotation,
            codec=stream.codec_context.name,
            transfer=from_container(trc),
            code_range="full" if rng == 2 or (rng != 1 and full_format) else "limited",
            color_trc=trc,
        )
    finally:
        container.close()


def _int_or(value, default: int) -> int:
    """An FFmpeg enum value (PyAV gives ints) as int, or ``default``."""
    try:
        return int(value)
    except (TypeError, ValueError):
        return default


def _luma(frame: av.VideoFrame) -> np.ndarray:
    """8-bit gray image of a decoded frame (the Y' plane when the format has one)."""
    fmt = frame.format
    component = fmt.components[0] if fmt.components else None
    planar_yuv = fmt.name.startswith(("yuv", "yuvj", "nv12", "nv21", "gray"))
    if planar_yuv and component is not None and component.bits == 8 and not fmt.is_rgb:
        plane = frame.planes[0]
        rows = np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size)
        return np.ascontiguousarray(rows[: frame.height, : frame.width])
    return frame.to_ndarray(format="gray")


def _iter_folder(path: Path, *, gray: bool) -> Iterator[np.ndarray]:
    files = _frame_files(path)
    if not files:
        raise MovieError(path, 0, f"folder holds no {'/'.join(FRAME_SUFFIXES)} frames")
    full_scale = _folder_full_scale(files)
    shape = None
    for index, file in enumerate(files):
        try:
            image = _read_image(file, gray=gray, full_scale=full_scale)
        except ValueError as err:
            raise MovieError(path, index, f"{file.name}: {err}") from err
        if shape is None:
            shape = image.shape
        elif image.shape != shape:
            raise MovieError(path, index, f"{file.name}: size {image.shape} != {shape}")
        yield image


def _iter_pyav(
    path: Path, *, gray: bool, threads: str, thread_count: int = 0, clock: FrameClock | None = None
) -> Iterator[np.ndarray]:
    container = _open_container(path)
    n_done = 0
    try:
        stream = container.streams.video[0]
        stream.thread_type = threads
        if thread_count:
            stream.codec_context.thread_count = thread_count
        n_reported, exact = _reported_frames(stream)
        stamps = None
        if clock is not None:
            clock.time_base, stamps = stream.time_base, clock.pts
        rotation = None
        try:
            for frame in container.decode(stream):
                if rotation is None:
                    rotation = _normalise_rotation(frame.rotation)
                image = _luma(frame) if gray else frame.to_ndarray(format="rgb24")
                if stamps is not None:
                    stamps.append(frame.pts)
                yield _rotate(image, rotation)
                n_done += 1
        except av.error.FFmpegError as err:
            raise MovieError(path, n_done, f"decode error: {err}") from err
    finally:
        container.close()
    _check_count(path, n_done, n_reported, exact)


def _iter_cv2(path: Path, *, gray: bool) -> Iterator[np.ndarray]:
    info = probe(path)
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise MovieError(path, 0, "OpenCV cannot open the movie")
    # Rotation is applied here from the container's display matrix, as in the PyAV path,
    # so both backends give the same frames whatever OpenCV's own default is.
    capture.set(cv2.CAP_PROP_ORIENTATION_AUTO, 0)
    n_done = 0
    try:
        while True:
            ok, image = capture.read()
            if not ok:
                break
            code = cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB
            yield _rotate(cv2.cvtColor(image, code), info.rotation_deg)
            n_done += 1
    finally:
        capture.release()
    _check_count(path, n_done, info.n_frames_reported, True)


def _check_count(path: Path, n_done: int, n_reported: int, exact: bool) -> None:
    if n_done == 0:
        raise MovieError(path, 0, "no decodable frame")
    # A count estimated from duration x rate can be off by a frame or two of rounding.
    slack = 0 if exact else max(2, int(0.02 * n_reported))
    if n_reported and n_done < n_reported - slack:
        raise MovieError(
            path, n_done, f"truncated: {n_done} of {n_reported} reported frames decoded"
        )


def prefetched(frames: Iterator[np.ndarray], depth: int) -> Iterator[np.ndarray]:
    """Run the iterator ``frames`` in a background thread, at most ``depth`` items ahead
    of the consumer.

    FFmpeg decodes with the GIL released, so decoding the next frames overlaps the
    caller's work on this one. The thread starts here, in the calling thread (it and the
    decoder's threads inherit its scheduling priority). Errors are re-raised in the
    consumer, in order; closing the returned iterator (or dropping it) stops the thread
    and closes ``frames`` (a movie). The items must be independent arrays (no buffer
    reused between them).
    """
    if depth < 1:
        raise ValueError(f"prefetch depth must be >= 1, got {depth}")
    return _Prefetched(frames, depth)


def is_prefetched(frames: object) -> bool:
    """True for an iterator made by :func:`prefetched` (it decodes ahead already)."""
    return isinstance(frames, _Prefetched)


def _put(buffer: queue.Queue, stop: threading.Event, item) -> bool:
    while not stop.is_set():
        try:
            buffer.put(item, timeout=0.05)
            return True
        except queue.Full:
            continue
    return False


def _prefetch_work(frames, buffer: queue.Queue, stop: threading.Event) -> None:
    """The decoding thread (holds no reference to its :class:`_Prefetched`, so that
    dropping that stops it)."""
    try:
        for frame in frames:
            if not _put(buffer, stop, ("frame", frame)):
                break
        else:
            _put(buffer, stop, ("end", None))
    except BaseException as err:  # handed to the consumer, raised there
        _put(buffer, stop, ("error", err))
    finally:
        close = getattr(frames, "close", None)
        if close is not None:
            close()


class _Prefetched:
    """:func:`prefetched`'s iterator."""

    def __init__(self, frames: Iterator[np.ndarray], depth: int) -> None:
        self._buffer: queue.Queue = queue.Queue(depth)
        self._stop = threading.Event()
        self._done = False
        self._thread = threading.Thread(target=_prefetch_work, name="cavrheo-decode",
                                        args=(frames, self._buffer, self._stop), daemon=True)  # fmt: skip
        self._thread.start()

    def __iter__(self) -> _Prefetched:
        return self

    def __next__(self) -> np.ndarray:
        if self._done:
            raise StopIteration
        kind, value = self._buffer.get()
        if kind == "frame":
            return value
        self.close()
        if kind == "error":
            raise value
        raise StopIteration

    def close(self) -> None:
        """Stop the decoding thread (it closes the movie) and wait for it."""
        self._done = True
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def __del__(self) -> None:
        if getattr(self, "_thread", None) is not None:
            try:
                self.close()
            except Exception:  # interpreter shutdown: nothing left to stop
                pass


def iter_frames(
    path: str | Path,
    *,
    gray: bool = True,
    threads: str = "AUTO",
    backend: str = "pyav",
    prefetch: int = 0,
    thread_count: int = 0,
    clock: FrameClock | None = None,
) -> Iterator[np.ndarray]:
    """Stream the frames of a movie, rotation applied.

    Parameters
    ----------
    path : str or Path
        Movie file or folder of ``.tif``/``.png`` frames (natural sort order:
        ``f2.png`` before ``f10.png``).
    gray : bool
        True: (H, W) uint8 luma; False: (H, W, 3) uint8 RGB.
    threads : {"AUTO", "FRAME", "SLICE", "NONE"}
        FFmpeg decoder threading (PyAV ``thread_type``).
    backend : {"pyav", "cv2"}
        Decoder. ``"cv2"`` exists for benchmarks only.
    prefetch : int
        Frames decoded ahead in a background thread (0: decode on demand). Memory is
        bounded by ``prefetch`` frames.
    thread_count : int
        FFmpeg decoder threads (PyAV ``thread_count``; 0: FFmpeg's automatic count,
        cores + 1 frame threads). For benchmarks.
    clock : FrameClock, optional
        Filled with each frame's presentation stamp as it is decoded (PyAV backend; a
        folder or ``cv2`` leaves it without a time base): :meth:`FrameClock.slots`.

    Returns
    -------
    Iterator[np.ndarray]
        One frame at a time, in display order. Arguments and the path's existence are
        checked at the call; decoding errors surface during iteration.

    Raises
    ------
    MovieError
        On open or decode failure, or after the last frame when fewer frames were
        decoded than the container reported (truncated file). Frames decoded before
        the failure have been yielded.
    ValueError
        Unknown ``threads`` or ``backend``.
    """
    if threads not in THREAD_TYPES:
        raise ValueError(f"threads must be one of {THREAD_TYPES}, got {threads!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if prefetch < 0:
        raise ValueError(f"prefetch must be >= 0, got {prefetch}")
    if thread_count < 0:
        raise ValueError(f"thread_count must be >= 0, got {thread_count}")
    path = _check_path(path)
    if path.is_dir():
        frames = _iter_folder(path, gray=gray)
    elif backend == "cv2":
        frames = _iter_cv2(path, gray=gray)
    else:
        frames = _iter_pyav(path, gray=gray, threads=threads, thread_count=thread_count,
                            clock=clock)  # fmt: skip
    return _Prefetched(frames, prefetch) if prefetch else frames
