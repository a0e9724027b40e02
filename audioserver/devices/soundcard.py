"""The sound-card device: a real DAC and ADC through PortAudio (python-sounddevice).

**Device time is the frame at the DAC's output now** (paper §3.2: the face and the sound follow
one clock, so the clock must be the sound the listener hears).  One audio thread loops: take
:attr:`Device.lock`, mix the next block of ``blocksize`` frames from the play ring, clip it once,
append it to the monitor ring, release the lock, and hand the block to PortAudio with a blocking
``write``, which returns only when the DAC has room, so the DAC's own clock paces it.  When a
write returns, ``handed`` frames have gone to the driver and ``latency`` of them are still ahead
of the output: what fills PortAudio's buffer (its size less ``write_available``) plus,
through PulseAudio, the sink's own latency as the sound server reports it
(:mod:`audioserver.devices.pulse_latency`).  ``handed − latency`` is an observation of the heard
frame; :class:`audioserver.dacclock.DacClock` turns the observations into a smooth, monotonic
clock and says when the sound jumped (an underrun, a stall, a latency step), which becomes a
``clock_discontinuity`` notice.

Plays can reach only frames not yet handed over: the mix point (``ring.position``) runs ahead of
the device time by the output latency, which ``latency()`` reports (and ``get_time`` with it).

**Full duplex.**  An input stream on the same device (by default) is read by a second thread.
Each block read is placed at the device times it was captured: the last frame read was captured
``read_available`` + the sound server's record buffer + the source's latency frames before now
(a monitor source's latency is negative: it carries a frame as the sink renders it, before it is
heard).  The offset from input frames to device times is the smallest recent such estimate (a late
wake-up only makes it look larger) and is re-anchored only when it moves by more than 1 ms; frames
lost before PortAudio (under load, through PulseAudio, with no overflow flag) are found from the
input's frame count against the device clock and become silence at their device times, with a
``clock_discontinuity`` notice (``source: "adc"``): :mod:`audioserver.devices.input_place`.
``record(source="input")`` returns what the ADC captured at those device times;
``record(source="monitor")`` what was sent to the DAC for them.  A device without input
says so when asked for it.

Why blocking I/O rather than PortAudio's callback: through the PulseAudio ALSA plugin the callback
ran at only 0.4-0.8x real time here (full duplex 0.55x), while blocking writes held 0.999x.

``sounddevice`` is imported only when a device is opened: a machine without PortAudio
(``libportaudio2``) gets a :class:`DeviceError` that says what to install.

Notices: PortAudio's output underflow flag (the DAC ran dry before our block arrived) becomes an
``underrun``; a jump of the heard frame, a ``clock_discontinuity`` (``jump`` frames, + forward);
a stream that stops or errors, ``device_lost``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np

from audioserver.dacclock import DacClock
from audioserver.devices.base import Device, DeviceError, DeviceNotice
from audioserver.devices.input_place import InputPlacement
from audioserver.devices.pulse_latency import PulseLatencyProbe, PulseReading
from audioserver.mixer import RecordRing

log = logging.getLogger("audioserver")

#: Seconds between two attempts to reopen a lost device.
REOPEN_S: float = 1.0


def load_sounddevice() -> Any:
    """Import python-sounddevice, turning a missing PortAudio into a clear :class:`DeviceError`."""
    try:
        import sounddevice  # late: it needs libportaudio, which a machine may lack
    except OSError as exc:
        raise DeviceError(
            f"the sounddevice backend needs the PortAudio library ({exc}); install it with "
            "'apt-get install libportaudio2' (or use --device loopback)"
        ) from None
    except ImportError as exc:
        raise DeviceError(
            f"the sounddevice backend needs python-sounddevice ({exc}); 'pip install sounddevice'"
        ) from None
    return sounddevice


def _usec_frames(usec: int | None, rate: int) -> int:
    return 0 if usec is None else round(usec * rate / 1_000_000)


class _NotStarted(Exception):
    """Stands for PortAudio's error before sounddevice is loaded (nothing raises it)."""


class SoundcardDevice(Device):
    """PortAudio output (and input) streams fed by audio threads; device time is the frame
    being heard (see the module doc)."""

    kind = "sounddevice"

    def __init__(
        self,
        *,
        output: int | str | None = None,
        input: int | str | None = None,
        duplex: bool = True,
        block_s: float = 0.01,
        latency: str | float = 0.05,
        pulse_probe: bool = True,
        **kwargs: Any,
    ) -> None:
        """``output``: PortAudio device index or name (None: the default output); ``input``:
        the input device (None: the same as ``output``, or the default input); ``duplex``:
        open the input at all; ``block_s``: seconds per block handed to the DAC; ``latency``:
        PortAudio's suggested latency in seconds (or ``"low"``/``"high"``); ``pulse_probe``: ask
        PulseAudio for the latency beyond PortAudio's buffer."""
        super().__init__(**kwargs)
        self.output = output
        self.input = input
        self.duplex = duplex
        self.blocksize = max(1, round(block_s * self.rate))
        self.suggested_latency = latency
        #: PortAudio's output buffer, frames (what its write_available says before any write)
        self.portaudio_buffer = 0
        self.input_ring = RecordRing(self.channels, self.record_ring.capacity)
        #: why there is no input, or None when the input is open
        self.input_error: str | None = "the device has not been started"
        self._stream: Any = None
        self._istream: Any = None
        self._threads: list[threading.Thread] = []
        #: what the audio threads catch: PortAudio's error (sounddevice.PortAudioError, known
        #: once sounddevice is loaded at start; before that no stream exists to fail)
        self._portaudio_error: type[Exception] = _NotStarted
        self._probe = PulseLatencyProbe() if pulse_probe else None
        self._dac = DacClock(self.rate)
        self._underflows = 0
        self._closing = False
        self._pacing = False
        #: where the input's frames go on the device clock (lost frames found)
        self.input_placement = InputPlacement(self.rate)
        #: the newest PulseAudio reading used
        self._reading: PulseReading | None = None
        #: Blocks handed to the DAC so far.
        self.blocks = 0

    # -- lifecycle -------------------------------------------------------------------------------

    def start(self) -> None:
        """Open and start the PortAudio streams; :class:`DeviceError` if no DAC opens (a missing
        ADC only leaves the device without input, which :attr:`input_error` explains)."""
        sd = load_sounddevice()
        self._portaudio_error = sd.PortAudioError
        stream, istream = self._open_streams(sd)
        if self._probe is not None:
            self._probe.start()
        with self.lock:
            self.started = True
        self._run_streams(stream, istream)

    def _open_streams(self, sd: Any) -> tuple[Any, Any]:
        """Open and start the output (and input) stream; :class:`DeviceError` if no DAC."""
        try:
            stream = sd.OutputStream(
                samplerate=self.rate,
                channels=self.channels,
                dtype="float32",
                device=self.output,
                blocksize=self.blocksize,
                latency=self.suggested_latency,
            )
        except (sd.PortAudioError, ValueError) as exc:  # ValueError: no such device
            raise DeviceError(f"cannot open a PortAudio output stream: {exc}") from None
        if "(" not in self.name:
            try:
                self.name = f"{self.name} ({sd.query_devices(stream.device)['name']})"
            except (sd.PortAudioError, ValueError):  # the name is cosmetic
                pass
        istream = self._open_input(sd)
        try:
            stream.start()
            if istream is not None:
                istream.start()
        except sd.PortAudioError as exc:
            stream.close()
            if istream is not None:
                istream.close()
            raise DeviceError(f"cannot start the PortAudio stream: {exc}") from None
        try:  # nothing written yet: all of PortAudio's buffer is free
            self.portaudio_buffer = int(stream.write_available)
        except sd.PortAudioError:  # a host API that does not say
            self.portaudio_buffer = 0
        if self.portaudio_buffer <= 0:
            self.portaudio_buffer = round(float(stream.latency) * self.rate) + self.blocksize
        return stream, istream

    def _run_streams(self, stream: Any, istream: Any) -> None:
        """Hand the streams to new audio threads."""
        with self.lock:
            self._stream, self._istream = stream, istream
            self._pacing = False
            self.input_placement.restart()
        self._threads = [threading.Thread(target=self._feed, name=f"dac-{self.name}", daemon=True)]
        if istream is not None:
            self._threads.append(
                threading.Thread(target=self._capture, name=f"adc-{self.name}", daemon=True)
            )
        for thread in self._threads:
            thread.start()

    def _stop_streams(self) -> None:
        """Let the audio threads leave (after their current block), then close the streams.
        Aborting a stream under a thread blocked in it can crash PortAudio, so the threads go
        first (a running stream returns a block within a block's time; a dead one at once)."""
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads = []
        for stream in (self._stream, self._istream):
            if stream is not None:
                try:
                    stream.abort()
                    stream.close()
                except self._portaudio_error:  # closing a broken stream
                    pass
        self._stream = self._istream = None

    def mark_lost(self, reason: str) -> None:
        """The device failed: report it, and start trying to reopen it (a restarted sound
        server, a card plugged back in) every :data:`REOPEN_S`."""
        with self.lock:
            first = self.lost is None
        super().mark_lost(reason)
        if first and not self._closing and self.started:
            threading.Thread(target=self._recover, name=f"reopen-{self.name}", daemon=True).start()

    def _recover(self) -> None:
        """The recovery thread: stop the dead streams, then reopen until it works."""
        self._stop_streams()
        sd = load_sounddevice()
        attempt = 0
        while not self._closing:
            time.sleep(REOPEN_S)
            if self._closing:
                return
            attempt += 1
            try:
                if attempt > 1:  # the device list is read once: look again (a card came back)
                    sd._terminate()
                    sd._initialize()
                stream, istream = self._open_streams(sd)
            except (DeviceError, sd.PortAudioError) as exc:  # still gone: try again
                log.debug("reopening %s failed: %s", self.name, exc)
                continue
            with self.lock:
                reason, self.lost = self.lost, None
                # the sound starts again now: what was due while it was lost is dropped, so the
                # clock goes on where it is (no hold, no jump)
                gap = self._now_locked() - self.ring.position
                if gap > 0:
                    self._consume_locked(gap, keep=False)
                self._notices.append(
                    DeviceNotice("device_restored", self._now_locked(), {"reason": reason or ""})
                )
            self._run_streams(stream, istream)
            return

    def _open_input(self, sd: Any) -> Any:
        """The input stream, or None with :attr:`input_error` saying why."""
        if not self.duplex:
            self.input_error = "the device was opened without input (output only)"
            return None
        wanted = self.input if self.input is not None else self.output
        try:
            istream = sd.InputStream(
                samplerate=self.rate,
                channels=self.channels,
                dtype="float32",
                device=wanted,
                blocksize=self.blocksize,
                latency=self.suggested_latency,
            )
        except (sd.PortAudioError, ValueError) as exc:  # no ADC, or not at this rate/channels
            where = wanted if wanted is not None else "the default device"
            self.input_error = f"no input could be opened on {where}: {exc}"
            return None
        self.input_error = None
        return istream

    def close(self) -> None:
        """Stop the audio threads and close the streams."""
        self._closing = True
        self._stop_streams()
        if self._probe is not None:
            self._probe.close()
        super().close()

    # -- the clock -------------------------------------------------------------------------------

    def _now_locked(self) -> int:
        return self._dac.frame_at(self.clock.now_ns())

    def _mix_point_locked(self) -> int:
        return self.ring.position

    def _downstream_frames(self) -> int:
        """Frames PulseAudio holds after PortAudio's buffer (0 when it reports nothing)."""
        reading = self._probe.latest() if self._probe is not None else None
        self._reading = reading
        return _usec_frames(reading.sink_usec if reading else None, self.rate)

    def output_latency(self, writable: int) -> int:
        """Frames from the frame handed to PortAudio last to the frame heard now, when
        ``writable`` frames of PortAudio's buffer are free: the rest of the buffer, and what
        PulseAudio holds after it."""
        return max(0, self.portaudio_buffer - writable) + self._downstream_frames()

    # -- the audio threads -----------------------------------------------------------------------

    def _feed(self) -> None:
        """The DAC thread: mix a block, hand it to the DAC (blocking), observe the clock."""
        stream, clock, block_ns = self._stream, self.clock, self.blocksize * 1e9 / self.rate
        portaudio_error = self._portaudio_error
        try:
            while not self._closing:
                with self.lock:
                    block = self._consume_locked(self.blocksize)
                began = clock.now_ns()
                underflowed = stream.write(block)
                now = clock.now_ns()
                try:
                    writable = int(stream.write_available)
                except portaudio_error:  # a host API that does not say
                    writable = self.blocksize
                latency = self.output_latency(writable)
                with self.lock:
                    self.blocks += 1
                    if now - began > 0.3 * block_ns:
                        self._pacing = True  # the write waited: the DAC is consuming
                    heard = self.ring.position - latency
                    if self._pacing and heard >= 0:
                        jump = self._dac.observe(now, heard, ceiling=self.ring.position)
                        if jump:
                            self._notices.append(
                                DeviceNotice(
                                    "clock_discontinuity",
                                    self._now_locked(),
                                    {"jump": jump, "latency_frames": latency, "source": "dac"},
                                )
                            )
                    if underflowed:
                        self._underflows += 1
                        self._notices.append(
                            DeviceNotice(
                                "underrun",
                                self._now_locked(),
                                {"source": "dac", "underflows": self._underflows},
                            )
                        )
        except portaudio_error as exc:  # any PortAudio failure loses the device
            if not self._closing:
                self.mark_lost(f"PortAudio write failed: {exc}")

    def _capture(self) -> None:
        """The ADC thread: read a block, place it at the device times it was captured."""
        stream, clock = self._istream, self.clock
        portaudio_error = self._portaudio_error
        try:
            while not self._closing:
                data, overflowed = stream.read(self.blocksize)
                try:
                    waiting = int(stream.read_available)
                except portaudio_error:  # not every host API says
                    waiting = 0
                # the clock after the count: a delay between the two (a busy host) can then
                # only make the block look captured later, which the placement's minimum
                # discards; read the other way round, frames that came meanwhile were counted
                # as captured before now, and the block was placed too early
                now = clock.now_ns()
                reading = self._reading
                upstream = 0
                if reading is not None and reading.source_usec is not None:
                    upstream = _usec_frames(reading.source_usec, self.rate) + _usec_frames(
                        reading.record_buffer_usec, self.rate
                    )
                with self.lock:
                    self._place_input_locked(
                        np.asarray(data, np.float32), now, waiting + upstream, bool(overflowed)
                    )
        except portaudio_error as exc:  # a failed input loses the input only
            if not self._closing and self.lost is None:
                with self.lock:
                    self.input_error = f"the input failed: {exc}"

    def _place_input_locked(
        self, block: np.ndarray, now_ns: int, after: int, overflowed: bool
    ) -> None:
        """Append an input block at its device times; ``after`` frames were captured after
        its last frame by ``now_ns``."""
        if not self._dac.started:
            return  # no device time yet: nothing to place it at
        last_time = self._dac.frame_at(now_ns) - after
        placed, jump = self.input_placement.place(block, now_ns, last_time, overflowed)
        ring = self.input_ring
        for start, frames in placed:
            if start > ring.end:
                ring.append_silence(start - ring.end)
            elif start < ring.end:
                frames = frames[ring.end - start :]
            if frames.shape[0]:
                ring.append(frames)
        if jump:
            self._notices.append(
                DeviceNotice(
                    "clock_discontinuity",
                    self._now_locked(),
                    {"jump": jump, "source": "adc"},
                )
            )

    # -- recording -------------------------------------------------------------------------------

    def _source_ring(self, source: str) -> RecordRing:
        if source == "monitor":
            return self.record_ring
        if source == "input":
            if self.input_error is not None:
                raise DeviceError(
                    f"device {self.index} ({self.name}) has no input: {self.input_error}; "
                    "record with source 'monitor' for what it played"
                )
            return self.input_ring
        return super()._source_ring(source)

    # -- description -----------------------------------------------------------------------------

    def info(self) -> dict[str, Any]:
        """Device info plus where the output latency comes from, and the input's state."""
        reading = self._reading
        return {
            **super().info(),
            "portaudio_buffer_frames": self.portaudio_buffer,
            "downstream_latency_frames": _usec_frames(
                reading.sink_usec if reading else None, self.rate
            ),
            "latency_source": "portaudio+pulseaudio"
            if reading and reading.sink_usec is not None
            else "portaudio",
            "input": self.input_error is None,
            "input_error": self.input_error,
            "input_offset_frames": self.input_placement.offset,
            "input_reanchors": self.input_placement.reanchors,
            "input_gaps": self.input_placement.gaps,
            "input_frames_lost": self.input_placement.frames_lost,
        }

    def service(self) -> list[DeviceNotice]:
        """Check the streams are alive; hand over the notices."""
        stream = self._stream
        if stream is not None and not self._closing and self.lost is None:
            dead = not stream.active or any(not t.is_alive() for t in self._threads[:1])
            if dead:
                self.mark_lost("the PortAudio stream is no longer active")
        return super().service()
