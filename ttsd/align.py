"""Forced alignment of recorded speech to its transcript: the phoneme stream of a recording, so the
face can speak a voice that ttsd did not synthesize (``decface align``,
``decface render --audio``).

The listener is pocketsphinx 5 (optional extra ``decface[align]``), whose wheel ships an en-us
acoustic model and dictionary:

1. the recording is mixed to mono, its DC removed, resampled to the model's 16 kHz
   (:func:`pcm.resample`), raised to a usable level when it is very quiet, padded
   with 100 ms of silence at both ends and given the faint noise floor every real converter has
   (pocketsphinx mis-tracks its noise estimate on exact digital silence);
2. the transcript goes through ttsd's front end (numbers, abbreviations, acronyms), so each
   word has a pronunciation: the model's dictionary where it has the word (with its alternate
   pronunciations), else ttsd's own (cmudict / letter-to-sound rules, mapped to ARPAbet by
   :mod:`ttsd.align_phones`);
3. a linear grammar of the words with optional silence or noise between them is decoded with
   Viterbi (no lattice "best path": that one may end anywhere), and a second pass aligns the
   phones and HMM states inside the words (``Decoder.set_alignment``) — on pieces of about
   20 s cut in pauses, since its memory grows with the square of the length; frames are 10 ms;
4. the score of that path is compared with a free phone loop over the same audio (a likelihood
   ratio): a transcript that does not match the audio scores far below the loop;
5. the model's phones become Table-3 phonemes (:mod:`ttsd.align_phones`) with start and
   duration in samples at the recording's own rate, contiguous from 0 to its last sample, SI for
   silence and noise — the timeline ``decface synth --timeline`` writes.  Three boundaries the
   model cannot hear are set by rule: a short pause it puts before or after a stop is that
   stop's closure; a stop before a longer pause, and P or B after one, take 70 ms of it as
   their closure; two phones with no audible boundary between them (the same phone twice, a
   stop the model heard no release of before another stop) share their span evenly;
6. each run of P, B and M is moved onto the closing and opening of the lips that the sound
   itself shows, where it shows them clearly (:mod:`ttsd.align_landmarks`): the face shuts its
   lips at a bilabial's middle, and the model's frames alone put some of those middles outside
   the closure.

Without a transcript the recording is first recognized with the model's language model and
aligned to what was recognized; the timing then rests on a recognition, which
:attr:`Alignment.recognized` and the timeline's metadata say.

Everything the caller can get wrong raises :class:`AlignError` (a ValueError) with a message
that names the problem and a :attr:`AlignError.kind`.
"""

from __future__ import annotations

import math
import os
import re
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any, Final

import numpy as np

import pcm
from pcm import AudioFileError, mix_down, resample, to_int16
from pcm.wav import MAX_RATE_HZ, MIN_RATE_HZ
from protocol.phones import Phone, timeline_json
from protocol.tts_ops import SpeechOptionError
from ttsd import frontend
from ttsd.align_landmarks import refine_closures
from ttsd.align_phones import FILLER_WORDS, to_arpabet, word_phones
from ttsd.arpabet import MappedPhone
from ttsd.errors import TextError
from ttsd.lexicon import cmu_arpabet
from ttsd.phonemes import SILENCE

#: The acoustic model's sample rate and frame rate (10 ms frames).
MODEL_RATE_HZ: Final[int] = 16_000
FRAMES_PER_SECOND: Final[int] = 100
#: Longest recording aligned in one call, seconds (split longer ones).
MAX_SECONDS: Final[float] = 600.0
#: The phone pass works on pieces of about this length, seconds (cut in pauses).
CHUNK_S: Final[float] = 20.0
#: Shortest recording worth aligning, seconds.
MIN_SECONDS: Final[float] = 0.1
#: A recording whose loudest 100 ms stays below this level (dBFS, RMS) is silent.
SILENT_DBFS: Final[float] = -50.0
#: Recordings quieter than this peak (dBFS) are raised to it before decoding.
QUIET_PEAK_DBFS: Final[float] = -20.0
#: Grammar probabilities of a pause and of a noise between two words, and of silence before
#: the first word and after the last (where a recording nearly always has some).
SILENCE_PROB: Final[float] = 0.005
NOISE_PROB: Final[float] = 0.001
EDGE_SILENCE_PROB: Final[float] = 1.0
#: A pause the model puts right before a stop or affricate and shorter than this (ms) is taken
#: as the stop's closure, which the model's silence resembles: the stop starts there instead.
#: Likewise a pause right after a stop, counted from the stop's start: the stop lasts over it.
CLOSURE_MAX_MS: Final[float] = 150.0
#: Decoder beams: wide, so an unusual voice still reaches the end of the grammar.
BEAM: Final[float] = 1e-80
WORD_BEAM: Final[float] = 1e-60
#: Added to every boundary the model reports (its frames are 25.6 ms windows every 10 ms).
BOUNDARY_OFFSET_MS: Final[float] = 0.0
#: Silence (the noise floor) added before and after the recording for the model, seconds: the
#: model misplaces phones in its first frames, so speech that starts within 50 ms of the
#: file's start came out up to 50 ms early.
PAD_S: Final[float] = 0.1
#: P or B after a longer pause gets this much of it as its closure, ms (acoustically a closure
#: is silence, but the lips close before the burst is heard); a stop before a longer pause is
#: made this long from it.
MIN_CLOSURE_MS: Final[float] = 70.0
#: Forced alignment minus free phone loop, acoustic score per speech frame (the model's scaled
#: log units), below which the transcript is taken not to match.  Set on bench/align_tune.txt
#: (8 voices x 20 sentences, each also aligned to two other sentences' text): matching text
#: scores -15 to -36 at 16 kHz and -17 to -44 at 8 kHz; another sentence's text -49 and below
#: at 16 kHz, -47 and below at 8 kHz (a third of those find no path at all).
MISMATCH_SCORE: Final[float] = -46.0

_lock = threading.Lock()
#: The flag that stops this thread's alignment (:func:`stop_when`), None: it runs to the end.
_stop: ContextVar[threading.Event | None] = ContextVar("ttsd_align_stop", default=None)


class AlignError(ValueError):
    """The recording or transcript cannot be aligned; ``kind`` says why:

    ``input`` (not a readable WAV file, too long, an empty transcript), ``no-speech`` (silence,
    noise, nothing recognized), ``mismatch`` (the transcript does not match the audio),
    ``unavailable`` (pocketsphinx is not installed), ``stopped`` (:func:`stop_when`'s flag
    was set)."""

    def __init__(self, message: str, kind: str = "input") -> None:
        super().__init__(message)
        self.kind = kind


@contextmanager
def stop_when(flag: threading.Event) -> Iterator[None]:
    """Within this block (in the thread that aligns), an alignment gives up once ``flag`` is
    set — another thread sets it, e.g. at a time limit — with :class:`AlignError` ``stopped``.
    A decoder pass cannot be interrupted, so the flag is looked at before each one: the work
    ends within one pass (the recording's length of decoding, at most) of the flag."""
    token = _stop.set(flag)
    try:
        yield
    finally:
        _stop.reset(token)


def _check_stop() -> None:
    flag = _stop.get()
    if flag is not None and flag.is_set():
        raise AlignError("the alignment was stopped (its time limit passed)", "stopped")


@dataclass(frozen=True, slots=True)
class Recording:
    """A recording read by :func:`read_wav`: int16 mono ``samples`` (channels mixed down) at
    its own ``sample_rate``."""

    samples: np.ndarray
    sample_rate: int
    channels: int = 1
    path: str = ""

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return len(self.samples) / self.sample_rate


@dataclass(frozen=True, slots=True)
class AlignedWord:
    """One transcript word: its text and span in samples (``end`` exclusive)."""

    text: str
    start: int
    end: int

    def to_json(self, sample_rate: int) -> dict[str, Any]:
        """``{"word", "start", "end"}`` in seconds."""
        return {
            "word": self.text,
            "start": round(self.start / sample_rate, 4),
            "end": round(self.end / sample_rate, 4),
        }


@dataclass(slots=True)
class Alignment:
    """The phoneme stream of a recording (Table-3 symbols, samples at ``sample_rate``)."""

    phones: list[Phone]
    sample_rate: int
    words: list[AlignedWord]
    transcript: str
    recognized: bool
    score: float
    warnings: list[str] = field(default_factory=list)

    @property
    def num_samples(self) -> int:
        """Length of the recording the phones cover."""
        return self.phones[-1].end if self.phones else 0

    def metadata(self) -> dict[str, Any]:
        """Where the timing came from (the timeline JSON's ``metadata``)."""
        meta: dict[str, Any] = {
            "source": f"decface align: pocketsphinx {_pocketsphinx_version()} forced alignment "
            "(en-us model, 10 ms frames)",
            "transcript": self.transcript,
            "transcript_from": "recognition" if self.recognized else "text",
            "score_per_frame": round(self.score, 1),
            "words": [w.to_json(self.sample_rate) for w in self.words],
        }
        if self.recognized:
            meta["note"] = RECOGNITION_NOTE
        return meta

    def timeline_json(self) -> dict[str, Any]:
        """The timeline of ``decface synth --timeline`` plus ``metadata``."""
        return timeline_json(self.phones, self.sample_rate, self.metadata())


RECOGNITION_NOTE: Final[str] = (
    "no transcript was given: the timing rests on a speech recognition of the audio, "
    "and wrong words give wrong mouth shapes"
)


def _pocketsphinx_version() -> str:
    try:
        return version("pocketsphinx")
    except Exception:  # noqa: BLE001 - only a label
        return "5"


# --- reading audio -------------------------------------------------------------------------


def read_wav(path: str | os.PathLike[str]) -> Recording:
    """Read a WAV file (any that :func:`pcm.read_wav` reads) as int16 mono.  Raises
    :class:`AlignError` for a missing, unreadable, non-WAV, empty or too long file (more than
    :data:`MAX_SECONDS`), before reading its samples where it can."""
    x, rate = read_wav_frames(path)
    return Recording(to_int16(mix_down(x)), int(rate), int(x.shape[1]), str(path))


def read_wav_frames(path: str | os.PathLike[str]) -> tuple[np.ndarray, int]:
    """A WAV file's frames as :func:`read_wav` reads them, channels kept: float64 (frames,
    channels) in [-1, 1], and the sample rate."""
    try:
        x, rate = pcm.read_wav(path, max_seconds=MAX_SECONDS)
    except AudioFileError as exc:
        raise AlignError(str(exc)) from None
    if len(x) == 0:
        raise AlignError(f"{path}: the WAV file holds no audio", "no-speech")
    return x, rate


# --- preparing audio for the model ---------------------------------------------------------


def to_model_rate(samples: np.ndarray, sample_rate: int) -> np.ndarray:
    """Mono samples (int16 or float in int16 scale) → float64 at 16 kHz (polyphase)."""
    return resample(samples, sample_rate, MODEL_RATE_HZ)


def level_dbfs(x: np.ndarray, rate: int, window_s: float = 0.1) -> float:
    """RMS level (dBFS, int16 scale) of the loudest ``window_s`` window."""
    n = max(1, round(window_s * rate))
    if len(x) <= n:
        rms = float(np.sqrt(np.mean(np.square(x)))) if len(x) else 0.0
    else:
        c = np.concatenate([[0.0], np.cumsum(np.square(x, dtype=np.float64))])
        rms = float(np.sqrt(max(0.0, float(np.max(c[n:] - c[:-n])) / n)))
    return 20 * math.log10(max(rms, 1e-9) / 32768.0)


def model_audio(samples: np.ndarray, sample_rate: int) -> np.ndarray:
    """The int16 16 kHz signal the model hears (module docstring, step 1), :data:`PAD_S` of
    silence added at both ends.  Raises
    :class:`AlignError` (``no-speech``) for a silent or too short recording."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim != 1:
        raise AlignError("expected mono samples")
    if len(x) < MIN_SECONDS * sample_rate:
        raise AlignError(
            f"the recording is {len(x) / sample_rate * 1000:.0f} ms long; too short to hold speech",
            "no-speech",
        )
    x = to_model_rate(x - float(np.mean(x)), sample_rate)
    level = level_dbfs(x, MODEL_RATE_HZ)
    if level < SILENT_DBFS:
        how = "digital silence" if level < -120 else f"its loudest 100 ms is at {level:.0f} dBFS"
        raise AlignError(f"no speech: the recording is silent ({how})", "no-speech")
    peak = float(np.max(np.abs(x)))
    floor = 32768.0 * 10 ** (QUIET_PEAK_DBFS / 20)
    if peak < floor:
        x = x * (floor / peak)
    pad = np.zeros(round(PAD_S * MODEL_RATE_HZ))
    x = np.concatenate([pad, x, pad])
    rng = np.random.default_rng(len(x))
    x = x + rng.integers(0, 2, len(x)) - rng.integers(0, 2, len(x))
    return to_int16(x, scale=1.0)


# --- the transcript ------------------------------------------------------------------------


@dataclass(slots=True)
class _Word:
    text: str
    key: str
    phonemes: tuple[str, ...]
    stress: tuple[int, ...]


_KEY = re.compile(r"[a-z0-9'][a-z0-9'._-]*")


def transcript_words(text: str) -> list[_Word]:
    """The words ttsd's front end reads in ``text`` with their DECtalk pronunciations."""
    words: list[_Word] = []
    try:
        for sentence in frontend.split_sentences(text):
            utt = frontend.analyze(sentence)
            for w in utt.words:
                phon = tuple(p for p in w.phonemes if p != SILENCE)
                if not phon:
                    continue
                key = w.text.lower()
                words.append(_Word(w.text, key, phon, tuple(w.stress)[: len(phon)]))
    except (TextError, SpeechOptionError) as exc:  # e.g. longer than MAX_TEXT_CHARS
        raise AlignError(f"transcript: {exc}") from None
    return words


def _is_filler(word: str) -> bool:
    """A silence or noise of the decoder (``<sil>``, ``[NOISE]``, ...), not a word."""
    return word in FILLER_WORDS or word.startswith("[")


def _plain_words(hypothesis: str) -> list[_Word]:
    return [_Word(w, w, (), ()) for w in hypothesis.split() if not _is_filler(w)]


# --- the decoder ---------------------------------------------------------------------------


def _model_paths() -> tuple[Path, Any]:
    try:
        import pocketsphinx  # an optional dependency (decface[align])
    except ImportError:
        raise AlignError(
            "alignment needs pocketsphinx 5: pip install 'decface[align]'", "unavailable"
        ) from None
    return Path(pocketsphinx.get_model_path()) / "en-us", pocketsphinx


def check_available() -> None:
    """Raise :class:`AlignError` (``unavailable``, saying how to install it) when pocketsphinx
    is not installed."""
    _model_paths()


def _decoder(with_lm: bool = False) -> Any:
    model, ps = _model_paths()
    kwargs: dict[str, Any] = dict(
        hmm=str(model / "en-us"), dict=str(model / "cmudict-en-us.dict"), loglevel="FATAL"
    )
    if with_lm:
        kwargs["lm"] = str(model / "en-us.lm.bin")
    else:
        kwargs.update(
            lm=None,
            fsgusefiller=False,
            bestpath=False,
            beam=BEAM,
            pbeam=BEAM,
            wbeam=WORD_BEAM,
            maxhmmpf=-1,
        )
    return ps.Decoder(**kwargs)


def _decode(decoder: Any, audio: np.ndarray) -> None:
    _check_stop()  # the one place the decoder runs: where a stopped alignment gives up
    with warnings.catch_warnings():  # deprecated in 5.x, but it is the noise-estimate reset
        warnings.simplefilter("ignore", DeprecationWarning)
        decoder.start_stream()
    decoder.start_utt()
    decoder.process_raw(audio.tobytes(), no_search=False, full_utt=True)
    decoder.end_utt()


def recognize(audio16: np.ndarray) -> str:
    """What the model's language model hears in int16 16 kHz audio (fillers removed)."""
    decoder = _decoder(with_lm=True)
    _decode(decoder, audio16)
    hyp = decoder.hyp()
    return " ".join(w.text for w in _plain_words(hyp.hypstr if hyp is not None else ""))


def _phone_loop_score(decoder: Any, audio16: np.ndarray) -> float:
    model, _ = _model_paths()
    decoder.add_allphone_file("_loop", str(model / "en-us-phone.lm.bin"))
    decoder.activate_search("_loop")
    _decode(decoder, audio16)
    return float(sum(s.ascore for s in decoder.seg() or ()))


@dataclass(slots=True)
class _Entry:
    """A word or phone of the decoder's alignment (start frame)."""

    name: str
    start: int
    children: list[_Entry]


@dataclass(slots=True)
class _Segment:
    symbol: str
    stress: int
    word: int
    start: int  # frame


def _add_pronunciations(decoder: Any, words: list[_Word], notes: list[str]) -> list[str]:
    """The grammar's word names; words the dictionary lacks are added with ttsd's
    pronunciation (words with no pronounceable phone are left out, with a note)."""
    names: list[str] = []
    added: list[tuple[str, str]] = []
    for i, w in enumerate(words):
        key = w.key if _KEY.fullmatch(w.key) else f"_w{i}"
        if decoder.lookup_word(key) is None:
            try:
                arpa = to_arpabet(w.phonemes)
            except KeyError:
                arpa = []
            if not arpa:
                notes.append(f"{w.text!r} has no pronunciation; left out of the alignment")
                names.append("")
                continue
            added.append((key, " ".join(arpa)))
            if len(notes) < 20:
                notes.append(
                    f"{w.text!r} is not in the model's dictionary: aligned with ttsd's "
                    f"pronunciation {' '.join(arpa)}"
                )
        names.append(key)
    for j, (key, pron) in enumerate(added):  # the last update applies them all
        decoder.add_word(key, pron, update=j == len(added) - 1)
    return names


def _word_pass(
    decoder: Any, audio16: np.ndarray, words: list[str]
) -> list[tuple[str, int, int]] | None:
    """Viterbi through the linear grammar of ``words`` with optional pauses and noises: the
    (word, first frame, last frame) segments, or None when no path reaches the last word."""
    n = len(words)
    transitions: list[tuple[int, int, float, str]] = [
        (i, i + 1, 1.0, w) for i, w in enumerate(words)
    ]
    for i in range(n + 1):
        edge = i in (0, n)
        transitions.append((i, i, EDGE_SILENCE_PROB if edge else SILENCE_PROB, "<sil>"))
        transitions.append((i, i, NOISE_PROB, "[NOISE]"))
    fsg = decoder.create_fsg("_align", 0, n, transitions)
    decoder.add_fsg("_align", fsg)
    decoder.activate_search("_align")
    _decode(decoder, audio16)
    if decoder.hyp() is None:
        return None
    return [(seg.word, seg.start_frame, seg.end_frame) for seg in decoder.seg()]


def _phone_pass(decoder: Any, audio16: np.ndarray, offset: int) -> tuple[list[_Entry], float]:
    """The phones and states inside the words the last word pass found (same audio); entries'
    frames shifted by ``offset``."""
    try:
        decoder.set_alignment()
        _decode(decoder, audio16)
        alignment = decoder.get_alignment()
    except RuntimeError:
        return [], -math.inf
    if alignment is None:
        return [], -math.inf
    # copied out at once: the alignment's memory belongs to the search, and the next search
    # frees it
    entries = [
        _Entry(w.name, w.start + offset, [_Entry(p.name, p.start + offset, []) for p in w])
        for w in alignment
    ]
    return entries, float(sum(p.score for p in alignment.phones()))


def _chunk_cuts(segs: list[tuple[str, int, int]], n_frames: int) -> list[int]:
    """Frames at which to cut the phone pass into pieces of about :data:`CHUNK_S` (its memory
    grows with the square of the length): in the middle of a pause, or at a word boundary
    when none comes for twice that long."""
    limit = round(CHUNK_S * FRAMES_PER_SECOND)
    cuts = [0]
    for word, first, last in segs:
        if _is_filler(word):
            middle = (first + last + 1) // 2
            if middle - cuts[-1] >= limit:
                cuts.append(middle)
        elif first - cuts[-1] >= 2 * limit:
            cuts.append(first)
    if len(cuts) > 1 and n_frames - cuts[-1] < limit // 4:
        cuts.pop()
    return cuts + [n_frames]


def _force_align(decoder: Any, audio16: np.ndarray, names: list[str]) -> tuple[list[_Entry], float]:
    """Word pass, then phone pass (piece by piece on long recordings); the word entries and
    their acoustic score, or ([], -inf) when no path reaches the end of the words."""
    live = [n for n in names if n]
    segs = _word_pass(decoder, audio16, live)
    if segs is None:
        return [], -math.inf
    n_frames = len(audio16) // 160
    cuts = _chunk_cuts(segs, n_frames)
    if len(cuts) == 2:
        return _phone_pass(decoder, audio16, 0)
    entries: list[_Entry] = []
    score = 0.0
    k = 0  # index into live of the next word
    for a, b in zip(cuts, cuts[1:], strict=False):
        count = sum(1 for w, first, _ in segs if a <= first < b and not _is_filler(w))
        chunk_words, k = live[k : k + count], k + count
        if not chunk_words:
            entries.append(_Entry("<sil>", a, [_Entry("SIL", a, [])]))
            continue
        piece = audio16[a * 160 : b * 160]
        if _word_pass(decoder, piece, chunk_words) is None:
            return [], -math.inf
        got, piece_score = _phone_pass(decoder, piece, a)
        if not got:
            return [], -math.inf
        entries += got
        score += piece_score
    return entries, score


def _segments(entries: list[_Entry], words: list[_Word], names: list[str]) -> list[_Segment]:
    order = [i for i, n in enumerate(names) if n]
    segs: list[_Segment] = []
    k = 0
    for entry in entries:
        name = re.sub(r"\(\d+\)$", "", entry.name)
        phones = entry.children
        if _is_filler(name) or not phones:
            segs.append(_Segment(SILENCE, 0, -1, entry.start))
            continue
        index = order[k] if k < len(order) else -1
        k += 1
        arpa = [p.name for p in phones]
        w = words[index] if index >= 0 else None
        try:
            mapped = word_phones(
                arpa,
                w.phonemes if w else (),
                w.stress if w else (),
                cmu_arpabet(w.key) if w else None,
            )
        except KeyError:
            mapped = [MappedPhone(SILENCE, 0, len(arpa))]
        j = 0
        for m in mapped:
            segs.append(
                _Segment(m.symbol, m.stress, index if m.symbol != SILENCE else -1, phones[j].start)
            )
            j += m.count
    return segs


_CLOSED: Final[frozenset[str]] = frozenset("P B T D K G CH JH".split())
#: The fewest frames the model gives a phone (three HMM states).
_MIN_FRAMES: Final[int] = 3


def _unheard_boundaries(segs: list[_Segment]) -> list[_Segment]:
    """Split evenly the span of two phones whose boundary the model cannot hear: the same
    phone twice ("same morning", "bus stop"), and stop + stop when the model gave the first its
    minimum three frames (it heard no release between the two closures)."""
    out = list(segs)
    for i in range(len(out) - 2):
        a, b, c = out[i], out[i + 1], out[i + 2]
        if a.symbol == SILENCE:
            continue
        twin = a.symbol == b.symbol
        if twin or (
            a.symbol in _CLOSED and b.symbol in _CLOSED and b.start - a.start <= _MIN_FRAMES
        ):
            middle = a.start + (c.start - a.start) // 2
            if a.start < middle < c.start and (twin or middle > b.start):
                out[i + 1] = _Segment(b.symbol, b.stress, b.word, middle)
    return out


def _closures(segs: list[_Segment]) -> list[_Segment]:
    """A pause next to a stop is its closure, which the model's silence resembles.  Right before
    the stop: a short one inside the speech is the stop's closure (:data:`CLOSURE_MAX_MS`); of a
    longer one, or of the leading silence, P and B take :data:`MIN_CLOSURE_MS`.  Right after a
    word-final stop (:func:`_closures_after`): likewise, the model having put the stop on the
    vowel's last frames and its closure into the pause."""
    out: list[_Segment] = []
    for s in _closures_after(segs):
        prev = out[-1] if out else None
        if prev is None or prev.symbol != SILENCE or s.symbol not in _CLOSED:
            out.append(s)
            continue
        pause_ms = (s.start - prev.start) * 1000 / FRAMES_PER_SECOND
        if len(out) > 1 and pause_ms < CLOSURE_MAX_MS:
            out[-1] = _Segment(s.symbol, s.stress, s.word, prev.start)
            continue
        if s.symbol in ("P", "B"):
            closure = min(
                round(MIN_CLOSURE_MS * FRAMES_PER_SECOND / 1000), s.start - prev.start - _MIN_FRAMES
            )
            s = _Segment(s.symbol, s.stress, s.word, s.start - max(0, closure))
        out.append(s)
    return out


def _closures_after(segs: list[_Segment]) -> list[_Segment]:
    """A pause right after a stop ("ship was", "hop over", "rope."): the model heard the lips or
    tongue close at the vowel's end and calls the silent closure that follows a pause, so a
    face would open its lips in the middle of the closure.  A short pause inside the speech
    (:data:`CLOSURE_MAX_MS`, counted from the stop's start) is all closure: the stop lasts to
    the next phone.  Of a longer one, or of the trailing silence, the stop takes as much as
    brings it to :data:`MIN_CLOSURE_MS`."""
    out: list[_Segment] = []
    for n, s in enumerate(segs):
        stop = out[-1] if out else None
        if s.symbol != SILENCE or stop is None or stop.symbol not in _CLOSED:
            out.append(s)
            continue
        nxt = segs[n + 1].start if n + 1 < len(segs) else None
        if nxt is not None and (nxt - stop.start) * 1000 / FRAMES_PER_SECOND < CLOSURE_MAX_MS:
            continue  # the whole pause is the stop's closure
        closure = round(MIN_CLOSURE_MS * FRAMES_PER_SECOND / 1000)
        room = (nxt - s.start - _MIN_FRAMES) if nxt is not None else closure
        s = _Segment(
            s.symbol, s.stress, s.word, max(s.start, min(stop.start + closure, s.start + room))
        )
        out.append(s)
    return out


def _frames_to_phones(segs: list[_Segment], rate: int, n_samples: int) -> list[Phone]:
    def sample(frame: int) -> int:
        t = frame / FRAMES_PER_SECOND - PAD_S + BOUNDARY_OFFSET_MS / 1000
        return min(n_samples, max(0, round(t * rate)))

    phones: list[Phone] = []
    for i, s in enumerate(segs):
        start = 0 if i == 0 else sample(s.start)
        end = n_samples if i == len(segs) - 1 else sample(segs[i + 1].start)
        if end <= start:
            continue
        if phones and s.symbol == SILENCE and phones[-1].symbol == SILENCE:
            last = phones[-1]
            phones[-1] = Phone(SILENCE, last.start, end - last.start)
            continue
        if phones and phones[-1].end != start:  # a dropped zero-length phone: close the gap
            start = phones[-1].end
        phones.append(Phone(s.symbol, start, end - start, s.stress, s.word))
    return phones


def _aligned_words(phones: list[Phone], words: list[_Word]) -> list[AlignedWord]:
    spans: dict[int, list[int]] = {}
    for p in phones:
        if p.word >= 0:
            span = spans.setdefault(p.word, [p.start, p.end])
            span[1] = p.end
    return [AlignedWord(words[i].text, s, e) for i, (s, e) in sorted(spans.items())]


def align(
    samples: np.ndarray, sample_rate: int, text: str | None = None, *, check: bool = True
) -> Alignment:
    """Align mono ``samples`` (int16 scale) at ``sample_rate`` to ``text``, or to a recognition
    of them when ``text`` is None.  Phones are Table-3 symbols in samples at ``sample_rate``,
    contiguous from 0 to ``len(samples)``.  Raises :class:`AlignError`; ``check=False`` keeps
    an alignment whose score says the transcript does not match (:data:`MISMATCH_SCORE`)."""
    if (
        isinstance(sample_rate, bool)
        or not isinstance(sample_rate, (int, np.integer))
        or not MIN_RATE_HZ <= sample_rate <= MAX_RATE_HZ
    ):
        raise AlignError(
            f"sample rate must be {MIN_RATE_HZ}..{MAX_RATE_HZ} Hz, got {sample_rate!r}"
        )
    if len(samples) > MAX_SECONDS * sample_rate:
        raise AlignError(
            f"{len(samples) / sample_rate:.0f} s of audio; at most "
            f"{MAX_SECONDS:g} s are aligned at a time"
        )
    rate = int(sample_rate)
    n_samples = len(samples)
    audio16 = model_audio(samples, rate)
    notes: list[str] = []
    recognized = text is None
    _model_paths()
    with _lock:
        if text is None:
            heard = recognize(audio16)
            if not heard:
                raise AlignError(
                    "no speech: nothing in the recording was recognized as words", "no-speech"
                )
            words = _plain_words(heard)
            notes.append(RECOGNITION_NOTE + f": {heard!r}")
        else:
            words = transcript_words(text)
            if not words:
                raise AlignError("the transcript has no words to align")
        decoder = _decoder()
        names = _add_pronunciations(decoder, words, notes)
        if not any(names):
            raise AlignError("no word of the transcript can be pronounced")
        entries, score = _force_align(decoder, audio16, names)
        loop = _phone_loop_score(decoder, audio16)
        segs = _segments(entries, words, names) if entries else []
        speech_frames = sum(
            (segs[i + 1].start if i + 1 < len(segs) else len(audio16) // 160) - s.start
            for i, s in enumerate(segs)
            if s.symbol != SILENCE
        )
        per_frame = (score - loop) / speech_frames if speech_frames > 0 else -math.inf
        if not entries or (check and per_frame < MISMATCH_SCORE):
            _refuse(audio16, recognized, per_frame)
    phones = _frames_to_phones(_unheard_boundaries(_closures(segs)), rate, n_samples)
    phones = refine_closures(phones, audio16, MODEL_RATE_HZ, rate, PAD_S)
    return Alignment(
        phones,
        rate,
        _aligned_words(phones, words),
        " ".join(w.text for w in words),
        recognized,
        per_frame,
        notes,
    )


def _refuse(audio16: np.ndarray, recognized: bool, per_frame: float) -> None:
    """Say why an alignment is refused: no speech at all, or a transcript that does not
    match what the recording says."""
    if recognized:
        raise AlignError(
            "no speech: the sounds recognized as words do not hold up in the "
            "alignment (noise or music?)",
            "no-speech",
        )
    heard = recognize(audio16)
    if not heard:
        raise AlignError(
            "no speech: the recording holds nothing recognizable as words "
            "(noise, music or silence?)",
            "no-speech",
        )
    how = (
        "no alignment reaches the end of the transcript"
        if per_frame == -math.inf
        else f"alignment score {per_frame:.0f} per frame, below {MISMATCH_SCORE:g}"
    )
    raise AlignError(
        f"the transcript does not match the recording ({how}); it sounds more like: {heard!r}",
        "mismatch",
    )


__all__ = [
    "AlignError",
    "AlignedWord",
    "Alignment",
    "MAX_SECONDS",
    "MODEL_RATE_HZ",
    "Recording",
    "align",
    "check_available",
    "read_wav",
    "read_wav_frames",
    "recognize",
    "resample",
    "stop_when",
    "to_model_rate",
]
