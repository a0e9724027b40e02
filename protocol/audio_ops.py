"""The audio server's ops ("decface-audio" protocol): the AudioFile-style contract (CRL 93/8).

Times are device sample frames (signed 64-bit ints, never seconds); ``device`` defaults to 0.
Sample data travels as msgpack bin in the request's or context's encoding, channels interleaved.
"""

from __future__ import annotations

from protocol.errors import ErrorCode as E
from protocol.paper import AUDIOFILE_PLAY_WINDOW_S
from protocol.schema import EventSpec, Field, OpSpec

#: Protocol name and version spoken by the audio server.
AUDIO_PROTOCOL: str = "decface-audio"
AUDIO_PROTOCOL_VERSION: int = 2

#: Default TCP port (AudioFile's) and environment variable naming the server.
AUDIO_DEFAULT_PORT: int = 1411
AUDIO_ENV_VAR: str = "AUDIOSERVER"

#: Encodings of sample data on the wire (bytes per sample: audioserver.codecs).
ENCODINGS: tuple[str, ...] = ("lin16", "float32", "ulaw", "alaw")
#: Context modes: "mix" adds to what is queued; "preempt" replaces it for the frames it covers.
MODES: tuple[str, ...] = ("mix", "preempt")

#: What ``record`` reads: the device's input (ADC) or its monitor (what it sent to the DAC).
RECORD_SOURCES: tuple[str, ...] = ("input", "monitor")

#: Most channels per device or context.
MAX_CHANNELS: int = 8
#: Most frames in one play or record request (8.2 s at 8 kHz).
MAX_PLAY_FRAMES: int = 65536
MAX_RECORD_FRAMES: int = 65536
#: Most bytes of sample data in one request or reply (float32 at MAX_CHANNELS).
MAX_AUDIO_BYTES: int = MAX_PLAY_FRAMES * MAX_CHANNELS * 4
#: Gain range in dB accepted for contexts and plays.
GAIN_DB_MIN: float = -120.0
GAIN_DB_MAX: float = 40.0
#: Most names in one subscribe/unsubscribe list.
MAX_EVENTS: int = 16
#: The play-ahead window (seconds): a play starting further ahead waits until it fits.
PLAY_WINDOW_S: float = AUDIOFILE_PLAY_WINDOW_S

#: A stream device's lead (ms): how far ahead of its device time its owner takes samples.
STREAM_LEAD_MS: float = 150.0
STREAM_LEAD_MIN_MS: float = 20.0
STREAM_LEAD_MAX_MS: float = 2000.0

#: Names of the events a client may subscribe to.
AUDIO_EVENT_NAMES: tuple[str, ...] = (
    "underrun",
    "late_data",
    "device_lost",
    "device_restored",
    "clock_discontinuity",
)


def _device(required: bool = False) -> Field:
    if required:
        return Field("device", "uint", unit="index", doc="device number")
    return Field("device", "uint", default=0, unit="index", doc="device number")


def _time(doc: str) -> Field:
    return Field("time", "int", unit="frames", doc=doc, min=0)


_CONTEXT = Field(
    "context",
    "uint",
    required=False,
    unit="id",
    doc="audio context id",
)
_GAIN_OPT = Field(
    "gain_db",
    "float",
    required=False,
    unit="dB",
    doc="gain applied to the samples",
    min=GAIN_DB_MIN,
    max=GAIN_DB_MAX,
)
_MODE_OPT = Field(
    "mode",
    "enum",
    required=False,
    choices=MODES,
    doc="mix with queued audio, or preempt (replace) it",
)
_ENC_OPT = Field(
    "encoding", "enum", required=False, choices=ENCODINGS, doc="sample encoding of data"
)
_CHAN_OPT = Field(
    "channels",
    "int",
    required=False,
    min=1,
    max=MAX_CHANNELS,
    unit="channels",
    doc="interleaved channels in data",
)
_DEVICE_MAP_DOC = "device map: id, name, backend, rate (Hz), channels, and backend-specific keys"

_DEV_ERR = (E.BadRequest, E.BadValue, E.BadDevice)
#: The one argument of subscribe and unsubscribe.
_EVENTS = Field(
    "events",
    "list",
    item="enum",
    choices=AUDIO_EVENT_NAMES,
    max_len=MAX_EVENTS,
    doc="event names",
)

OPS_AUDIO: dict[str, OpSpec] = {
    spec.name: spec
    for spec in (
        OpSpec(
            "get_time",
            "The device's present time in frames, its rate, and the server's monotonic clock at "
            "that reading (paper §3.2: the device clock is the one time base).",
            args=(_device(),),
            result=(
                Field("device", "uint", unit="index", doc="device number"),
                Field(
                    "time",
                    "int",
                    unit="frames",
                    doc="device time: the frame at the DAC's output (being heard) now",
                ),
                Field("rate", "int", unit="Hz", doc="device sample rate"),
                Field(
                    "monotonic_ns",
                    "int",
                    unit="ns",
                    doc="server's time.monotonic_ns() at the reading",
                ),
                Field(
                    "latency",
                    "int",
                    required=False,
                    unit="frames",
                    doc="output latency: a play can reach frames from time + latency on "
                    "(absent: 0)",
                ),
            ),
            errors=_DEV_ERR,
        ),
        OpSpec(
            "play",
            "Queue samples to start at device time `time`, mixed with other clients' audio. "
            "Frames whose time has passed are dropped and counted; a play reaching beyond the "
            f"play window ({AUDIOFILE_PLAY_WINDOW_S:g} s ahead) is held, and the connection not "
            "read, until it fits; the reply then says when it was accepted.",
            args=(
                _device(),
                _time("device time of the first frame"),
                Field(
                    "data",
                    "bytes",
                    max_len=MAX_AUDIO_BYTES,
                    unit="bytes",
                    doc="samples, channels interleaved; length a multiple of the frame size",
                ),
                Field(
                    "encoding",
                    "enum",
                    required=False,
                    choices=ENCODINGS,
                    doc="sample encoding; default: the context's, else lin16",
                ),
                Field(
                    "channels",
                    "int",
                    required=False,
                    min=1,
                    max=MAX_CHANNELS,
                    unit="channels",
                    doc="interleaved channels; default: the context's, else 1",
                ),
                _CONTEXT,
                _GAIN_OPT,
                _MODE_OPT,
            ),
            result=(
                Field(
                    "accepted_time",
                    "int",
                    unit="frames",
                    doc="device time when the server accepted the samples",
                ),
                Field("start", "int", unit="frames", doc="device time of the first frame"),
                Field("frames", "int", unit="frames", doc="frames in the request"),
                Field(
                    "dropped",
                    "int",
                    unit="frames",
                    doc="frames dropped because their time had passed",
                ),
            ),
            errors=(
                E.BadRequest,
                E.BadValue,
                E.BadLength,
                E.BadMatch,
                E.BadDevice,
                E.BadContext,
                E.BadAlloc,
            ),
        ),
        OpSpec(
            "record",
            "Samples the device heard from device time `time`: its input (the ADC, placed at "
            "the device times it was captured) or its monitor (what it sent to the DAC for those "
            "times).  With block=true the reply waits until all frames exist; with block=false "
            "it returns the frames available now (possibly none).",
            args=(
                _device(),
                _time("device time of the first frame wanted"),
                Field(
                    "frames",
                    "int",
                    min=0,
                    max=MAX_RECORD_FRAMES,
                    unit="frames",
                    doc="frames wanted",
                ),
                Field(
                    "encoding",
                    "enum",
                    default="lin16",
                    choices=ENCODINGS,
                    doc="encoding of the returned data",
                ),
                Field("block", "bool", default=True, doc="wait until all frames exist"),
                Field(
                    "source",
                    "enum",
                    default="input",
                    choices=RECORD_SOURCES,
                    doc="input: what the ADC captured; monitor: what was sent to the DAC "
                    "(the same on loopback and null devices)",
                ),
            ),
            result=(
                Field("time", "int", unit="frames", doc="device time of the first returned frame"),
                Field("frames", "int", unit="frames", doc="frames returned"),
                Field("data", "bytes", unit="bytes", doc="samples, channels interleaved"),
                Field("encoding", "enum", choices=ENCODINGS, doc="encoding of data"),
            ),
            errors=(E.BadRequest, E.BadValue, E.BadLength, E.BadMatch, E.BadDevice),
        ),
        OpSpec(
            "create_context",
            "Create an audio context: per-client defaults for play (gain, mode, encoding, "
            "channels) on one device.",
            args=(
                _device(),
                Field(
                    "gain_db",
                    "float",
                    default=0.0,
                    unit="dB",
                    min=GAIN_DB_MIN,
                    max=GAIN_DB_MAX,
                    doc="gain applied to played samples",
                ),
                Field(
                    "mode",
                    "enum",
                    default="mix",
                    choices=MODES,
                    doc="mix with queued audio, or preempt (replace) it",
                ),
                Field(
                    "encoding",
                    "enum",
                    default="lin16",
                    choices=ENCODINGS,
                    doc="sample encoding of play data",
                ),
                Field(
                    "channels",
                    "int",
                    default=1,
                    min=1,
                    max=MAX_CHANNELS,
                    unit="channels",
                    doc="interleaved channels in play data",
                ),
            ),
            result=(Field("context", "uint", unit="id", doc="the new context's id"),),
            errors=(E.BadRequest, E.BadValue, E.BadDevice, E.BadAlloc),
        ),
        OpSpec(
            "set_context",
            "Change some of a context's attributes; absent ones keep their values.",
            args=(
                Field("context", "uint", unit="id", doc="audio context id"),
                _GAIN_OPT,
                _MODE_OPT,
                _ENC_OPT,
                _CHAN_OPT,
            ),
            result=(),
            errors=(E.BadRequest, E.BadValue, E.BadContext),
        ),
        OpSpec(
            "free_context",
            "Free a context.",
            args=(Field("context", "uint", unit="id", doc="audio context id"),),
            result=(),
            errors=(E.BadRequest, E.BadValue, E.BadContext),
        ),
        OpSpec(
            "flush",
            "Discard this client's queued audio from device time `time` on (only that "
            "context's when `context` is given).",
            args=(_device(), _time("device time from which queued audio is discarded"), _CONTEXT),
            result=(Field("flushed", "int", unit="frames", doc="frames discarded"),),
            errors=(E.BadRequest, E.BadValue, E.BadMatch, E.BadDevice, E.BadContext),
        ),
        OpSpec(
            "list_devices",
            "Every device of the server.",
            args=(),
            result=(
                Field("devices", "list", item="map", doc=_DEVICE_MAP_DOC + ", one per device"),
            ),
            errors=(E.BadRequest,),
        ),
        OpSpec(
            "query_device",
            "One device's map.",
            args=(_device(required=True),),
            result=(
                Field("id", "uint", unit="index", doc="device number"),
                Field("name", "str", doc="device name"),
                Field("backend", "str", doc="loopback, sounddevice, null or stream"),
                Field("rate", "int", unit="Hz", doc="sample rate"),
                Field("channels", "int", unit="channels", doc="channels"),
            ),
            open_result=True,
            errors=_DEV_ERR,
        ),
        OpSpec(
            "open_stream_device",
            "Open a new device whose DAC is this connection's own output (a web page's "
            "AudioContext): the connection takes its mixed samples ahead with `stream_take` and "
            "reports the frame at its output with `stream_report`; its device time is built "
            "from those reports (the Device time contract holds for it).  The device belongs "
            "to this connection and is lost when it closes; other clients play on it by index.",
            args=(
                Field("rate", "int", min=1000, max=384000, unit="Hz", doc="sample rate"),
                Field(
                    "channels",
                    "int",
                    default=1,
                    min=1,
                    max=MAX_CHANNELS,
                    unit="channels",
                    doc="channels",
                ),
                Field(
                    "lead_ms",
                    "float",
                    default=STREAM_LEAD_MS,
                    min=STREAM_LEAD_MIN_MS,
                    max=STREAM_LEAD_MAX_MS,
                    unit="ms",
                    doc="how far ahead of the device time samples are handed over",
                ),
            ),
            result=(
                Field("device", "uint", unit="index", doc="the new device's number"),
                Field("rate", "int", unit="Hz", doc="sample rate"),
                Field("lead_frames", "int", unit="frames", doc="the lead in frames"),
            ),
            errors=(E.BadRequest, E.BadValue, E.BadAlloc),
        ),
        OpSpec(
            "stream_take",
            "The owner of a stream device takes its next mixed samples: from the frames taken "
            "so far up to the lead past its device time (none, when none are due: it never "
            "waits, so the owner's `stream_report`s, answered in order, are never held).  "
            "With `lead_ms` the owner sets the lead from then on (an adaptive lead: what its "
            "link and output need now; a shorter one hands nothing until the device time "
            "catches up, the clock never moves for it).",
            args=(
                _device(required=True),
                Field(
                    "max_frames",
                    "int",
                    default=MAX_PLAY_FRAMES,
                    min=1,
                    max=MAX_PLAY_FRAMES,
                    unit="frames",
                    doc="most frames returned",
                ),
                Field(
                    "encoding",
                    "enum",
                    default="lin16",
                    choices=ENCODINGS,
                    doc="encoding of the returned data",
                ),
                Field(
                    "lead_ms",
                    "float",
                    required=False,
                    min=STREAM_LEAD_MIN_MS,
                    max=STREAM_LEAD_MAX_MS,
                    unit="ms",
                    doc="the device's lead from now on (absent: unchanged)",
                ),
            ),
            result=(
                Field("time", "int", unit="frames", doc="device time of the first frame"),
                Field("frames", "int", unit="frames", doc="frames returned"),
                Field("data", "bytes", unit="bytes", doc="samples, channels interleaved"),
                Field("encoding", "enum", choices=ENCODINGS, doc="encoding of data"),
            ),
            errors=(E.BadRequest, E.BadValue, E.BadDevice, E.BadAccess),
        ),
        OpSpec(
            "stream_report",
            "The owner of a stream device says which frame is at its output now (the frame "
            "being heard), and how many frames its output has run dry for in all so far.",
            args=(
                _device(required=True),
                Field("heard", "int", min=0, unit="frames", doc="device frame at the output now"),
                Field(
                    "underrun_frames",
                    "int",
                    default=0,
                    min=0,
                    unit="frames",
                    doc="frames of silence the output played for want of samples, in all",
                ),
            ),
            result=(
                Field("time", "int", unit="frames", doc="the device time after the report"),
                Field(
                    "jump",
                    "int",
                    unit="frames",
                    doc="the clock discontinuity the report revealed (0: none)",
                ),
            ),
            errors=(E.BadRequest, E.BadValue, E.BadDevice, E.BadAccess),
        ),
        OpSpec(
            "subscribe",
            "Receive the named events (from every device) from now on.",
            args=(_EVENTS,),
            result=(),
            errors=(E.BadRequest, E.BadValue, E.BadLength),
        ),
        OpSpec(
            "unsubscribe",
            "Stop receiving the named events.",
            args=(_EVENTS,),
            result=(),
            errors=(E.BadRequest, E.BadValue, E.BadLength),
        ),
    )
}

_STAMP = (
    Field("device", "uint", unit="index", doc="device number"),
    Field("device_time", "int", unit="frames", doc="device time when it happened"),
    Field("wall_time_ns", "int", unit="ns", doc="server's time.time_ns() when it happened"),
)

#: The events the audio server pushes; every body has the stamp fields plus its own.
EVENTS_AUDIO: dict[str, EventSpec] = {
    spec.name: spec
    for spec in (
        EventSpec(
            "underrun",
            "The device needed samples that were not ready in time.",
            _STAMP
            + (
                Field(
                    "frames", "int", required=False, unit="frames", doc="frames of silence inserted"
                ),
            ),
        ),
        EventSpec(
            "late_data",
            "Frames of a play arrived after their time and were dropped.",
            _STAMP
            + (
                Field("frames", "int", required=False, unit="frames", doc="frames dropped"),
                Field(
                    "time",
                    "int",
                    required=False,
                    unit="frames",
                    doc="the play's requested start time",
                ),
            ),
        ),
        EventSpec(
            "device_lost",
            "The device stopped working (e.g. the DAC went away, the sound "
            "server died); every op on it answers BadDevice until `device_restored`.",
            _STAMP + (Field("reason", "str", required=False, doc="what happened"),),
        ),
        EventSpec(
            "device_restored",
            "The device works again (the server reopened it); its "
            "clock went on from where it was, monotonic, and the audio due while it was "
            "lost was dropped.",
            _STAMP + (Field("reason", "str", required=False, doc="what it had been lost for"),),
        ),
        EventSpec(
            "clock_discontinuity",
            "The sound jumped against the device clock (an underrun, a stalled or "
            "restarted sound server, an output latency step): the clock moves by `jump` "
            "frames, forward at once, backward by holding still until the sound is there "
            "(it never runs backward).",
            _STAMP
            + (
                Field(
                    "jump",
                    "int",
                    required=False,
                    unit="frames",
                    doc="where the sound is minus where the clock was (+: forward)",
                ),
                Field(
                    "latency_frames",
                    "int",
                    required=False,
                    unit="frames",
                    doc="the output latency then",
                ),
                Field(
                    "source",
                    "str",
                    required=False,
                    doc="dac (the output) or adc (the input's placement)",
                ),
            ),
        ),
    )
}
