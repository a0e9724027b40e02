"""``decface render``: the main offline job — a spoken sentence to a video with sound."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from facesynth.cli_args import add_frame_arguments, add_look_arguments
from facesynth.cli_fit import add_face_arguments, face_from_args
from protocol.paper import PAPER_SAMPLE_RATE_HZ
from protocol.tts_ops import MAX_TEXT_CHARS, check_text
from service.cli import add_offline_speech_arguments


class _Once(argparse.Action):
    """An output option that may be given once: a second would silently replace the first."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        if getattr(namespace, self.dest) is not None:
            parser.error(f"{option_string} given twice: give it once (one file each)")
        setattr(namespace, self.dest, values)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``decface render`` to the ``decface`` parser."""
    p = sub.add_parser(
        "render",
        help="render spoken text (or a recording) to a video with sound (no sound card, display "
        "or daemons needed)",
        description="Speak TEXT and render the talking face: .mp4 (H.264+AAC), .gif, or a folder "
        "of PNG frames (a path without suffix).  With --audio the face speaks a recording "
        "instead, aligned to its transcript (--text) or, without one, to a recognition of it; "
        "the clip's sound is the recording.",
        epilog="exit status: 0 written; 1 the render failed (nothing is written); 2 missing or "
        "conflicting arguments, or with --audio a recording that cannot be read; with --audio "
        "also 3 no speech in the recording, 4 the transcript does not match it, 5 pocketsphinx "
        "is not installed (pip install 'decface[align]'); with --engine 1 also when the "
        "engine fails (its message says how); with --face PHOTO the statuses of "
        "decface fit (3 no face, 4 a face that cannot be animated, 5 no detector).",
    )
    p.add_argument(
        "text", metavar="TEXT", nargs="?", help="the text to speak; '-' reads standard input"
    )
    p.add_argument(
        "--audio",
        type=Path,
        metavar="WAV",
        help="speak this recording (a WAV file, any rate and channel count) instead "
        "of synthesizing TEXT; --voice, --rate, --comma, --period and --sample-rate "
        "then do not apply",
    )
    p.add_argument(
        "--text",
        dest="transcript",
        metavar="TEXT",
        help="what the --audio recording says (TEXT may be given instead); without "
        "it the recording is recognized and the timing rests on that recognition",
    )
    p.add_argument(
        "--engine",
        metavar="CMD",
        help="speak TEXT with another TTS engine instead of the Klatt voices: a "
        "preset (espeak-ng, flite) or a command template such as "
        "'flite -voice slt -t {text} -o {out}'; the mouth follows a forced "
        "alignment of its speech to TEXT (pocketsphinx); --rate applies where the "
        "template holds {rate} (words per minute) or {stretch} (flite's "
        "duration_stretch), as the presets do; --voice, --comma, --period and "
        "--sample-rate do not",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="with --audio: render even when the transcript seems not to match",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        action=_Once,
        help="output clip: OUT.mp4, OUT.gif or a folder",
    )
    add_offline_speech_arguments(p)
    p.add_argument("--sample-rate", type=int, default=PAPER_SAMPLE_RATE_HZ, help="audio rate, Hz")
    add_frame_arguments(p)
    p.add_argument("--mode", choices=("texture", "wireframe"), default="texture")
    add_look_arguments(p)
    p.add_argument("--muscles", action="store_true", help="draw the six muscles over the face")
    p.add_argument("--wav", type=Path, action=_Once, help="also write the speech as a WAV file")
    p.add_argument(
        "--timeline",
        type=Path,
        action=_Once,
        help="also write the phoneme timeline (.json ours, .tsv Rhubarb, "
        ".rhubarb.json Rhubarb JSON, .jsonl Polly speech marks)",
    )
    p.add_argument("--timeline-format", choices=("json", "rhubarb-tsv", "rhubarb-json", "polly"))
    p.add_argument("--lead-in", type=float, default=0.0, help="seconds of rest before speech")
    p.add_argument("--tail", type=float, default=0.0, help="seconds of rest after speech")
    p.add_argument("--seed", type=int, default=1, help="blink schedule seed")
    add_face_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


#: Exit status for each kind of alignment failure (as ``decface align``).
ALIGN_EXIT_STATUS = {"input": 2, "no-speech": 3, "mismatch": 4, "unavailable": 5}


def run(args: argparse.Namespace) -> int:
    """Handle ``decface render``."""
    # here, not at the top: clip loads the synthesizer, the renderer and PyAV (~1 s)
    from facesynth.clip import (
        ClipOptions,
        print_progress,
        render_clip,
        render_engine,
        render_recording,
    )
    from ttsd.api import EngineError, TextError, check_speakable

    def fail(message: str, status: int) -> int:
        print(f"decface render: {message}", file=sys.stderr)
        return status

    if args.text is not None and args.transcript is not None:
        return fail("give the text once: TEXT or --text", 2)
    text = args.transcript if args.transcript is not None else args.text
    if text == "-":
        text = sys.stdin.read(MAX_TEXT_CHARS + 1)  # one more: too long is then told
    if text is not None:
        try:
            check_text(text)
        except ValueError as exc:
            return fail(str(exc), 2)
    if args.audio is None and text is None:
        return fail("give the TEXT to speak (or --audio RECORDING.wav)", 2)
    if args.output is None and args.wav is None and args.timeline is None:
        return fail("give -o OUT.mp4 (or --wav / --timeline)", 2)
    if not (0 <= args.lead_in <= 60 and 0 <= args.tail <= 60):
        return fail("--lead-in and --tail must be 0..60 s", 2)
    if args.force and args.audio is None:
        return fail("--force applies to --audio only", 2)
    if args.engine is not None and args.audio is not None:
        return fail("give --engine (to speak TEXT) or --audio (a recording), not both", 2)
    if args.engine is not None and text is None:
        return fail("--engine needs the TEXT to speak", 2)
    if args.audio is None and text is not None:
        try:  # an empty or unspeakable text would make a clip of silence: refused, nothing written
            check_speakable(text)
        except TextError as exc:
            return fail(str(exc), 2)
    face, status = face_from_args(args, "render")
    if status:
        return status
    trajectory = args.trajectory
    voice = args.voice or "paul"
    if args.audio is None and args.engine is None:
        from ttsd.api import voice_for

        try:
            voice = voice_for(args.voice, args.piper_model)
        except ValueError as exc:
            return fail(str(exc), 2)
    options = ClipOptions(
        voice=voice,
        rate_wpm=args.rate,
        comma_ms=args.comma,
        period_ms=args.period,
        sample_rate=args.sample_rate,
        fps=args.fps,
        size=args.size,
        mode=args.mode,
        trajectory=trajectory,
        expression=args.expression,
        overlay_muscles=args.muscles,
        blink_seed=args.seed,
        lead_in_s=args.lead_in,
        tail_s=args.tail,
        face=face,
    )
    progress = None if args.quiet else print_progress
    # what each source writes besides the clip, and how it reports progress: the same for all
    writes = {
        "wav": args.wav,
        "timeline": args.timeline,
        "timeline_format": args.timeline_format,
        "progress": progress,
    }
    try:
        if args.audio is not None:
            report = render_recording(
                args.audio,
                text,
                args.output,
                options,
                **writes,
                force=args.force,
            )
        elif args.engine is not None:
            assert text is not None
            report = render_engine(args.engine, text, args.output, options, **writes)
        else:
            report = render_clip(text, args.output, options, **writes)
    except EngineError as exc:
        return fail(str(exc), 1)
    except ValueError as exc:
        kind = getattr(exc, "kind", None)
        return fail(str(exc), ALIGN_EXIT_STATUS.get(kind, 2) if kind else 1)
    except (KeyError, OSError, RuntimeError) as exc:
        return fail(str(exc), 1)
    if report.recognized:
        print(
            "decface render: no transcript given: the timing rests on a speech recognition, "
            f"which heard: {report.transcript!r}",
            file=sys.stderr,
        )
    for warning in report.warnings:
        if not warning.startswith("no transcript"):
            print(f"warning: {warning}", file=sys.stderr)
    what = "of the recording" if args.audio is not None else "of speech"
    print(
        f"{', '.join(report.outputs)}: {report.frames} frames at {report.fps:g} fps, "
        f"{report.audio_seconds:.2f} s {what} at {report.sample_rate} Hz "
        f"(rendered in {report.render_seconds:.2f} s)"
    )
    return 0
