"""``decface`` subcommands: audio client commands (time, play, record).

They use the blocking client (no event loop needed); heavy imports (numpy, scipy) happen in the
handlers so ``decface --help`` stays fast.  ``--server`` defaults to ``$AUDIOSERVER``, then
127.0.0.1:1411, as AudioFile's ``AUDIOFILE`` (CRL 93/8).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from protocol.audio_ops import MAX_PLAY_FRAMES, MAX_RECORD_FRAMES
from service.cli import add_client_tls_arguments, client_tls_from_args
from service.tokens import read_token

if TYPE_CHECKING:  # numpy and the client (trio) load in the handlers, not for --help
    from audioserver.blocking import BlockingAudioClient

#: Seconds between "now" and the default start time of ``decface play``.
PLAY_LEAD_S: float = 0.1


def _frames(text: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        msg = f"expected a device time in frames, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"device time must be 0 .. 2**63-1, got {value}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0 < value <= 3600:
        raise argparse.ArgumentTypeError(f"seconds must be within (0, 3600], got {text!r}")
    return value


def _server_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--server",
        metavar="HOST:PORT",
        default=None,
        help="audio server (default: $AUDIOSERVER, else 127.0.0.1:1411)",
    )
    p.add_argument("--device", type=int, default=0, metavar="N", help="device number (0)")
    p.add_argument(
        "--token-file",
        metavar="F",
        default=None,
        help="token for a non-loopback server (default: $DECFACE_TOKEN_FILE)",
    )
    add_client_tls_arguments(p)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``time``, ``play`` and ``record`` to the ``decface`` parser."""
    p = sub.add_parser(
        "time",
        help="print the audio device's time (frames) and rate",
        description="Print the audio server's device time in frames and its sample rate.",
    )
    _server_arg(p)
    p.set_defaults(handler=run_time)

    p = sub.add_parser(
        "play",
        help="play a WAV file on the audio server",
        description="Play a WAV file (converted to mono, resampled to the device "
        "rate) at device time FRAMES (default: now + 0.1 s); prints "
        "the start time once the server accepted it, and exits when "
        "the device has played it (the server drops a departed "
        "client's queued audio).",
    )
    p.add_argument(
        "file", metavar="FILE.wav", help="WAV file: 8-32-bit PCM or float, any rate and channels"
    )
    _server_arg(p)
    p.add_argument(
        "--at",
        type=_frames,
        default=None,
        metavar="FRAMES",
        help="device time of the first sample (default: now + 0.1 s)",
    )
    p.add_argument("--gain-db", type=float, default=None, metavar="DB", help="gain in dB")
    p.set_defaults(handler=run_play)

    p = sub.add_parser(
        "record",
        help="record what the audio device heard into a WAV file",
        description="Record S seconds of what the device's input (its ADC; "
        "on the loopback device, what it played) heard from device "
        "time FRAMES (default: now) into a 16-bit WAV file.",
    )
    p.add_argument("out", metavar="OUT.wav", help="WAV file to write")
    p.add_argument(
        "--seconds", type=_seconds, required=True, metavar="S", help="how long to record"
    )
    _server_arg(p)
    p.add_argument(
        "--at",
        type=_frames,
        default=None,
        metavar="FRAMES",
        help="device time of the first recorded frame (default: now)",
    )
    p.add_argument(
        "--monitor",
        action="store_true",
        help="record what the device sent to the DAC instead of its input",
    )
    p.set_defaults(handler=run_record)


def _fail(message: str) -> int:
    print(f"decface: error: {message}", file=sys.stderr)
    return 1


def _connect(args: argparse.Namespace) -> BlockingAudioClient:
    from audioserver.blocking import BlockingAudioClient  # here: it loads trio

    return BlockingAudioClient.connect(
        args.server,
        client_name=f"decface {args.command}",
        timeout=None,
        token=read_token(args.token_file),
        tls=client_tls_from_args(args),
    )


def _guard(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn the errors a user can cause into one clear line and exit status 1."""

    def handler(args: argparse.Namespace) -> int:
        from audioserver.client_base import AudioServerError  # here: it loads trio

        try:
            return run(args)
        except AudioServerError as exc:
            return _fail(str(exc))
        except (ValueError, OSError, EOFError) as exc:
            return _fail(str(exc))

    handler.__doc__ = run.__doc__
    return handler


@_guard
def run_time(args: argparse.Namespace) -> int:
    """``decface time``: print the device time (frames) and the rate (Hz)."""
    with _connect(args) as audio:
        reading = audio.get_time(args.device)
    print(f"{reading.time} frames  {reading.rate} Hz  ({reading.time / reading.rate:.3f} s)")
    return 0


@_guard
def run_play(args: argparse.Namespace) -> int:
    """``decface play``: play a WAV file (any :func:`pcm.read_wav` reads) at a device time,
    mixed to mono and resampled to the device's rate; print the start time."""
    import numpy as np

    import pcm
    from audioserver.codecs import Encoding, encode

    samples, rate = pcm.read_wav(args.file)
    with _connect(args) as audio:
        device_rate = audio.get_time(args.device).rate
        mono = pcm.resample(pcm.mix_down(samples), rate, device_rate)
        data = encode(np.clip(mono, -1.0, 1.0).astype(np.float32), Encoding.LIN16)
        # "now" once the samples are ready: resampling (and scipy's first import) takes time
        now = audio.get_time(args.device)
        start = args.at if args.at is not None else now.time + now.frames(PLAY_LEAD_S)
        dropped = 0
        chunk = MAX_PLAY_FRAMES
        total = len(data) // 2
        for offset in range(0, max(total, 1), chunk):
            part = data[2 * offset : 2 * (offset + chunk)]
            result = audio.play(
                start + offset, part, device=args.device, encoding="lin16", gain_db=args.gain_db
            )
            dropped += result.dropped
        seconds = total / now.rate
        print(
            f"start {start} frames  ({total} frames, {seconds:.3f} s at {now.rate} Hz"
            + (f"; {dropped} late frames dropped" if dropped else "")
            + ")",
            flush=True,
        )
        # The server drops a departed client's queued audio, so stay until it has been played.
        _wait_until(audio, args.device, start + total)
    return 0


def _wait_until(audio: BlockingAudioClient, device: int, frame: int) -> None:
    """Return once the device has played every frame before ``frame``.

    A blocking one-frame ``record`` of the last frame is answered only when the device has
    played it, so this waits on the device's own clock, never on a guess.
    """
    if frame > 0:
        audio.record(frame - 1, 1, device=device, block=True, source="monitor")


@_guard
def run_record(args: argparse.Namespace) -> int:
    """``decface record``: record what the device heard into a 16-bit WAV file."""
    with _connect(args) as audio:
        now = audio.get_time(args.device)
        channels = 1
        for dev in audio.devices:
            if dev.get("id") == args.device:
                channels = int(dev.get("channels", 1))
        start = args.at if args.at is not None else now.time
        total = now.frames(args.seconds)
        parts: list[bytes] = []
        got = 0
        while got < total:
            want = min(MAX_RECORD_FRAMES, total - got)
            rec = audio.record(
                start + got,
                want,
                device=args.device,
                encoding="lin16",
                source="monitor" if args.monitor else "input",
            )
            if rec.frames == 0:
                break
            if rec.time != start + got:
                raise ValueError(
                    f"the device no longer holds frames from {start + got} "
                    f"(its history starts at {rec.time})"
                )
            parts.append(rec.data)
            got += rec.frames
    import numpy as np

    from pcm import write_wav

    heard = np.frombuffer(b"".join(parts), "<i2").reshape(-1, channels)
    write_wav(args.out, heard, now.rate)
    print(
        f"recorded {got} frames from {start} ({got / now.rate:.3f} s at {now.rate} Hz) "
        f"into {args.out}"
    )
    return 0
