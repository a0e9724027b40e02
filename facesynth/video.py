"""Clip writers: MP4 (H.264 + AAC through PyAV, whose wheel ships ffmpeg), GIF, PNG frame folders.

Every writer takes RGB uint8 frames one at a time, so a long render never holds the whole clip in
memory.  Audio is int16 mono at the synthesizer's rate; the MP4 writer resamples it to 48 kHz AAC,
the rate every player handles.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Protocol

import av
import numpy as np
from PIL import Image

from pcm.encoded import encode_mono

#: AAC output rate: the common rate all players and editors accept.
MP4_AUDIO_RATE_HZ = 48_000


class FrameWriter(Protocol):
    """What :func:`open_writer` returns."""

    def write(self, frame: np.ndarray) -> None: ...

    def close(self, audio: np.ndarray | None = None, sample_rate: int | None = None) -> None: ...


def _check_frame(frame: np.ndarray, size: tuple[int, int]) -> None:
    w, h = size
    if frame.dtype != np.uint8 or frame.shape != (h, w, 3):
        raise ValueError(
            f"expected a ({h}, {w}, 3) uint8 RGB frame, got {frame.shape} {frame.dtype}"
        )


def _check_threads(encoder_threads: int) -> None:
    if encoder_threads < 0:
        raise ValueError(f"encoder_threads must be 0 (auto) or more, got {encoder_threads}")


class Mp4Writer:
    """H.264 (yuv420p, CRF 18) video with AAC audio; the audio is added when the clip is closed.

    ``encoder_threads``: 0 lets x264 pick from the machine's cores (a frame split into slices
    encoded side by side, the caller waiting for them: one clip made faster), 1 encodes in the
    calling thread alone (the least CPU per frame; for many clips made side by side, one per
    core, where slice threads only contend with the other clips for the same cores)."""

    def __init__(
        self, path: Path, size: tuple[int, int], fps: float, encoder_threads: int = 0
    ) -> None:
        w, h = size
        if w % 2 or h % 2:
            raise ValueError(f"MP4 (yuv420p) needs an even width and height, got {w}x{h}")
        _check_threads(encoder_threads)
        self.size = size
        self._container = av.open(str(path), mode="w")
        rate = Fraction(fps).limit_denominator(1001)
        self._video = self._container.add_stream("libx264", rate=rate)
        self._video.width, self._video.height = w, h
        self._video.pix_fmt = "yuv420p"
        self._video.options = {"crf": "18", "preset": "veryfast"}
        self._video.codec_context.thread_count = encoder_threads
        self._audio = self._container.add_stream("aac", rate=MP4_AUDIO_RATE_HZ)
        self._audio.layout = "mono"

    def write(self, frame: np.ndarray) -> None:
        """Encode one RGB frame."""
        _check_frame(frame, self.size)
        vf = av.VideoFrame.from_ndarray(frame, format="rgb24")
        for packet in self._video.encode(vf):
            self._container.mux(packet)

    def close(self, audio: np.ndarray | None = None, sample_rate: int | None = None) -> None:
        """Flush the video, encode ``audio`` (int16 mono at ``sample_rate``) and close the file."""
        for packet in self._video.encode():
            self._container.mux(packet)
        if audio is not None and sample_rate:
            encode_mono(self._container, self._audio, audio, sample_rate)
        self._container.close()


class GifWriter:
    """An animated GIF (no sound), written with Pillow when the clip is closed."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.path, self.size, self.fps = path, size, fps
        self._frames: list = []

    def write(self, frame: np.ndarray) -> None:
        """Quantize and keep one frame (GIFs are palette images)."""
        _check_frame(frame, self.size)
        image = Image.fromarray(frame)
        self._frames.append(image.quantize(colors=255, method=Image.Quantize.MEDIANCUT))

    def close(self, audio: np.ndarray | None = None, sample_rate: int | None = None) -> None:
        """Write the GIF; GIF has no audio track, so ``audio`` is ignored (use ``--wav``)."""
        if not self._frames:
            raise ValueError("no frames to write")
        ms = max(20, round(1000 / self.fps))
        self._frames[0].save(
            self.path, save_all=True, append_images=self._frames[1:], duration=ms, loop=0
        )


class PngFolderWriter:
    """One PNG per frame, ``frame_00000.png`` …, in a folder."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.path, self.size = path, size
        path.mkdir(parents=True, exist_ok=True)
        self._n = 0

    def write(self, frame: np.ndarray) -> None:
        """Write the next frame's PNG."""
        _check_frame(frame, self.size)
        Image.fromarray(frame).save(self.path / f"frame_{self._n:05d}.png", compress_level=1)
        self._n += 1

    def close(self, audio: np.ndarray | None = None, sample_rate: int | None = None) -> None:
        """Nothing is buffered; PNG frames carry no audio (use ``--wav``)."""


def open_writer(
    path: Path, size: tuple[int, int], fps: float, encoder_threads: int = 0
) -> FrameWriter:
    """A writer chosen by ``path``'s suffix: ``.mp4``/``.mov``/``.mkv``, ``.gif``, or no suffix
    (or a trailing slash) for a PNG frame folder; ``encoder_threads`` as :class:`Mp4Writer`
    takes it (the other formats encode in the calling thread)."""
    _check_threads(encoder_threads)
    suffix = path.suffix.lower()
    if suffix in (".mp4", ".mov", ".mkv", ".m4v"):
        return Mp4Writer(path, size, fps, encoder_threads)
    if suffix == ".gif":
        return GifWriter(path, size, fps)
    if suffix == "" or str(path).endswith("/"):
        return PngFolderWriter(path, size, fps)
    raise ValueError(
        f"unknown output type {suffix!r}: use .mp4, .gif, or a folder name for PNG frames"
    )
