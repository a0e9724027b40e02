"""Offline clips (``decface render``): the same synthesis and face code as the live system, clocked
by the sample count instead of the audio server.

Frame k shows the face at device time t_k = round(k · R / fps) samples after the clip's first
sample, drawn by the live face client's own :class:`~facesynth.painter.FacePainter` from a
timeline holding the one utterance at T0 = the lead-in — exactly what the live loop computes from
``get_time() − T0`` (paper §3.2, §3.4) — so a clip and a live run of the same text show the same
mouth, blinks and breathing at the same instant.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from facesynth.lipsync_export import export_timeline, format_for_path
from facesynth.outputs import Outputs
from facesynth.painter import FacePainter
from facesynth.sync import Timeline, Track
from facesynth.video import open_writer
from pcm.wav import write_wav
from protocol.paper import PAPER_DISPLAY_RATE_HZ, PAPER_FRAME_SIZE, PAPER_SAMPLE_RATE_HZ
from protocol.phones import Phone
from protocol.tts_ops import DEFAULT_RATE_WPM
from ttsd import api as tts


@dataclass(frozen=True)
class ClipOptions:
    """How to speak and draw a clip."""

    voice: str = "paul"
    rate_wpm: float = DEFAULT_RATE_WPM
    comma_ms: float | None = None
    period_ms: float | None = None
    sample_rate: int = PAPER_SAMPLE_RATE_HZ
    fps: float = float(PAPER_DISPLAY_RATE_HZ)
    size: tuple[int, int] = PAPER_FRAME_SIZE
    mode: str = "texture"
    trajectory: str = "cosine"
    expression: str | None = None
    overlay_muscles: bool = False
    blink_seed: int = 1
    #: seconds of rest before the speech starts and after it ends
    lead_in_s: float = 0.0
    tail_s: float = 0.0
    #: the face's mesh file (None: the shipped face)
    face: Path | None = None
    #: threads of the MP4 encoder (:class:`~facesynth.video.Mp4Writer`): 0 as many as it
    #: picks for this machine, 1 the rendering thread alone (one clip per core, a batch)
    encoder_threads: int = 0


@dataclass
class ClipReport:
    """What a render produced."""

    frames: int
    fps: float
    audio_samples: int
    sample_rate: int
    render_seconds: float
    outputs: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: for a recording: the words it was aligned to, and whether they came from a recognition
    transcript: str = ""
    recognized: bool = False

    @property
    def audio_seconds(self) -> float:
        """Duration of the speech track."""
        return self.audio_samples / self.sample_rate


def frame_times(num_samples: int, sample_rate: int, fps: float) -> np.ndarray:
    """Device times (samples) of each frame: enough frames to cover ``num_samples``."""
    if fps <= 0 or not math.isfinite(fps):
        raise ValueError(f"fps must be a positive number, got {fps}")
    n = max(1, math.ceil(num_samples * fps / sample_rate))
    return np.round(np.arange(n) * (sample_rate / fps)).astype(np.int64)


def print_progress(done: int, total: int, started: float) -> None:
    """A one-line progress bar on standard error (frames done of total, frames per second)."""
    width = 30
    filled = int(width * done / max(total, 1))
    rate = done / max(time.perf_counter() - started, 1e-9)
    sys.stderr.write(
        f"\rrendering [{'#' * filled}{'.' * (width - filled)}] "
        f"{done}/{total} frames {rate:6.1f} fps"
    )
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


@dataclass(frozen=True)
class ExtraOutputs:
    """What one render writes besides the one clip and one timeline a command line names (a
    batch line asks for several): more clips, each encoded from the same frames, more
    timelines as ``(path, format)`` pairs (:func:`~facesynth.lipsync_export.format_for_path`'s
    format names), and the sound file name the timelines cite (default: the WAV's path)."""

    clips: tuple[Path, ...] = ()
    timelines: tuple[tuple[Path, str], ...] = ()
    sound_file: str | None = None


@dataclass(frozen=True)
class _Targets:
    """What one render writes (each None: not that one) and how it reports progress; at least
    one output, else ValueError before anything is synthesized or read."""

    out: Path | None
    wav: Path | None
    timeline: Path | None
    timeline_format: str | None
    progress: Callable[[int, int, float], None] | None
    extra: ExtraOutputs = ExtraOutputs()

    def __post_init__(self) -> None:
        if not (self.clips or self.timelines or self.wav is not None):
            raise ValueError("nothing to write: give an output clip, --wav or --timeline")

    @property
    def clips(self) -> list[Path]:
        """Every clip to encode."""
        return ([self.out] if self.out is not None else []) + list(self.extra.clips)

    @property
    def timelines(self) -> list[tuple[Path, str]]:
        """Every timeline to export, with its format."""
        first = self.timeline
        named = (
            [] if first is None else [(first, format_for_path(str(first), self.timeline_format))]
        )
        return named + list(self.extra.timelines)


def render_clip(
    text: str,
    out: Path | None,
    options: ClipOptions = ClipOptions(),
    *,
    wav: Path | None = None,
    timeline: Path | None = None,
    timeline_format: str | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    extra: ExtraOutputs = ExtraOutputs(),
) -> ClipReport:
    """Speak ``text`` with ttsd's offline API and write the talking face to ``out``.

    ``out``'s suffix picks the container (``.mp4`` H.264+AAC, ``.gif``, or a folder of PNGs);
    ``wav`` and ``timeline`` are written too when given.  Outputs appear only once all of them
    are complete (:class:`~facesynth.outputs.Outputs`).
    """
    targets = _Targets(out, wav, timeline, timeline_format, progress, extra)
    started = time.perf_counter()
    speech = tts.synthesize(
        text,
        voice=options.voice,
        rate_wpm=options.rate_wpm,
        comma_ms=options.comma_ms,
        period_ms=options.period_ms,
        sample_rate=options.sample_rate,
    )
    return _write_clip(
        speech.phones,
        speech.samples,
        speech.sample_rate,
        list(speech.warnings),
        options,
        targets,
        started,
    )


def render_engine(
    engine: str,
    text: str,
    out: Path | None,
    options: ClipOptions = ClipOptions(),
    *,
    wav: Path | None = None,
    timeline: Path | None = None,
    timeline_format: str | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    extra: ExtraOutputs = ExtraOutputs(),
) -> ClipReport:
    """The face speaking ``text`` in another TTS engine's voice (``engine``: a preset such as
    ``espeak-ng`` / ``flite`` or a command template, :func:`ttsd.api.synthesize_with_engine`),
    lip-synced to its speech by forced alignment to ``text``; the clip's sound is the engine's
    at its own sample rate.  ``options``' rate applies where the engine's template holds
    ``{rate}`` or ``{stretch}`` (the presets do); its voice, pauses and sample rate do not.  Raises
    ValueError (a bad engine) or ttsd's ``EngineError`` before writing anything."""
    targets = _Targets(out, wav, timeline, timeline_format, progress, extra)
    started = time.perf_counter()
    speech = tts.synthesize_with_engine(engine, text, rate_wpm=options.rate_wpm)
    if not len(speech.samples):
        raise ValueError("nothing to say: the text has no words")
    return _write_clip(
        speech.phones,
        speech.samples,
        speech.sample_rate,
        list(speech.warnings),
        options,
        targets,
        started,
    )


def render_recording(
    audio: Path,
    text: str | None,
    out: Path | None,
    options: ClipOptions = ClipOptions(),
    *,
    wav: Path | None = None,
    timeline: Path | None = None,
    timeline_format: str | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    force: bool = False,
    extra: ExtraOutputs = ExtraOutputs(),
) -> ClipReport:
    """The face speaking a recording: ``audio`` (a WAV file, any rate and channel count) is
    aligned to its transcript ``text`` (None: to a recognition of it) by ttsd's aligner, and the
    clip's sound is the recording itself (mixed to mono, at its own rate; an MP4 carries it as
    48 kHz AAC).  ``options``' voice, rate, pauses and sample rate do not apply.  Raises
    ValueError (ttsd's ``AlignError``, whose ``kind`` says why) before writing anything when the
    recording cannot be aligned; ``force`` keeps an alignment whose transcript seems not to
    match.
    """
    targets = _Targets(out, wav, timeline, timeline_format, progress, extra)
    started = time.perf_counter()
    recording = tts.read_audio(audio)
    result = tts.align(recording.samples, recording.sample_rate, text, check=not force)
    report = _write_clip(
        result.phones,
        recording.samples,
        recording.sample_rate,
        list(result.warnings),
        options,
        targets,
        started,
    )
    report.transcript = result.transcript
    report.recognized = result.recognized
    return report


def _write_clip(
    phones: Sequence[Phone],
    samples: np.ndarray,
    rate: int,
    warnings: list[str],
    options: ClipOptions,
    targets: _Targets,
    started: float,
) -> ClipReport:
    """Draw ``phones`` (samples since the first of ``samples``) over ``samples`` and write the
    clip, WAV and timeline, all or none."""
    wav, progress = targets.wav, targets.progress
    lead = round(options.lead_in_s * rate)
    tail = round(options.tail_s * rate)
    audio = np.concatenate(
        [np.zeros(lead, np.int16), samples.astype(np.int16), np.zeros(tail, np.int16)]
    )
    report = ClipReport(0, options.fps, len(audio), rate, 0.0, warnings=warnings)
    sound_file = targets.extra.sound_file
    if sound_file is None:
        sound_file = str(wav or "")
    with Outputs() as outputs:
        if wav is not None:
            write_wav(outputs.path(wav), audio, rate)
            report.outputs.append(str(wav))
        shifted = [p.shifted(lead) for p in phones]
        for timeline, fmt in targets.timelines:
            outputs.path(timeline).write_text(
                export_timeline(shifted, rate, fmt, sound_file=sound_file, total_samples=len(audio))
            )
            report.outputs.append(str(timeline))
        if targets.clips:
            painter = FacePainter(
                sample_rate=rate,
                origin=0,
                size=options.size,
                mode=options.mode,
                trajectory=options.trajectory,
                expression=options.expression,
                blink_seed=options.blink_seed,
                overlay_muscles=options.overlay_muscles,
                face=options.face,
            )
            utterances = Timeline()
            utterances.add(Track(id=1, device=0, t0=lead, sample_rate=rate, phones=list(phones)))
            times = frame_times(len(audio), rate, options.fps)
            writers = []
            for clip in targets.clips:
                folder = clip.suffix == "" or str(clip).endswith("/")
                writers.append(
                    open_writer(
                        outputs.path(clip, folder=folder),
                        options.size,
                        options.fps,
                        options.encoder_threads,
                    )
                )
            t0 = time.perf_counter()
            for k, t in enumerate(times):
                frame, _aperture = painter.render(painter.state_at(utterances, int(t)))
                for writer in writers:
                    writer.write(frame)
                if progress and (k % 10 == 0 or k == len(times) - 1):
                    progress(k + 1, len(times), t0)
            for writer in writers:
                writer.close(audio, rate)
            report.frames = len(times)
            report.outputs += [str(clip) for clip in targets.clips]
        outputs.commit()
    report.render_seconds = time.perf_counter() - started
    return report
