"""pcm: every common WAV kind read back as written; resampling length, pitch and timing; the
compressed formats written; bad files refused with the file's name and the fault."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pcm import AudioFileError, mix_down, read_wav, resample, to_int16, write_wav
from pcm.encoded import check_suffix, write_audio
from protocol.tts_ops import SAMPLE_RATES

RATE = 11025


def _tone(n: int = RATE, f: float = 440.0, amp: float = 0.5) -> np.ndarray:
    return amp * np.sin(2 * np.pi * f * np.arange(n) / RATE)


@pytest.mark.parametrize(
    "width,tolerance", [(1, 1 / 128), (2, 1 / 32768), (3, 2**-23), (4, 2**-31)]
)
@pytest.mark.parametrize("channels", [1, 2, 6])
def test_pcm_round_trip_of_every_width_and_channel_count(tmp_path, width, tolerance, channels):
    x = np.stack([_tone(800, 300 + 100 * c) for c in range(channels)], axis=1)
    write_wav(tmp_path / "x.wav", x, RATE, width=width)
    got, rate = read_wav(tmp_path / "x.wav")
    assert rate == RATE and got.shape == (800, channels)
    assert np.max(np.abs(got - x)) <= tolerance


def test_int16_is_written_as_it_is(tmp_path):
    x = np.array([-32768, -1, 0, 1, 32767], np.int16)
    write_wav(tmp_path / "x.wav", x, 8000)
    got, _ = read_wav(tmp_path / "x.wav")
    assert np.array_equal(to_int16(got[:, 0]), x)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_float_wav_is_read(tmp_path, dtype):
    from scipy.io import wavfile

    x = np.stack([_tone(), -_tone()], axis=1)
    wavfile.write(tmp_path / "f.wav", RATE, x.astype(dtype))
    got, rate = read_wav(tmp_path / "f.wav")
    assert rate == RATE and got.shape == x.shape and np.allclose(got, x, atol=1e-6)


def test_an_empty_wav_reads_as_no_frames(tmp_path):
    write_wav(tmp_path / "e.wav", np.zeros((0, 2)), 8000)
    got, rate = read_wav(tmp_path / "e.wav")
    assert got.shape == (0, 2) and rate == 8000


@pytest.mark.parametrize(
    "case,words",
    [
        ("missing", "no such file"),
        ("folder", "is a folder"),
        ("text", "not a WAV file"),
        ("truncated", "not a WAV file"),
        ("rate", "sample rate 1000 Hz"),
        ("too-long", "at most 2 s"),
    ],
)
def test_bad_files_are_refused_with_their_name(tmp_path, case, words):
    path = tmp_path / "in.wav"
    if case == "folder":
        path.mkdir()
    elif case == "text":
        path.write_text("a transcript, not a recording\n" * 10)
    elif case == "truncated":
        write_wav(path, _tone(), RATE)
        path.write_bytes(path.read_bytes()[:30])
    elif case == "rate":
        write_wav(path, _tone(100), 1000)
    elif case == "too-long":
        write_wav(path, _tone(3 * RATE), RATE)
    with pytest.raises(AudioFileError, match=words) as info:
        read_wav(path, max_seconds=2)
    assert str(path) in str(info.value)


def test_mix_down_is_the_channels_mean():
    assert np.array_equal(mix_down(np.array([[1.0, 3.0], [-2.0, 2.0]])), [2.0, 0.0])
    assert np.array_equal(mix_down(np.array([5, 6], np.int16)), [5.0, 6.0])


@pytest.mark.parametrize("rate,to", [(44100, 8000), (8000, 48000), (22050, 16000), (7919, 8000)])
def test_resample_keeps_time_zero_length_and_pitch(rate, to):
    n = rate // 2
    x = np.zeros(n)
    x[n // 2] = 1.0  # a click in the middle stays in the middle
    y = resample(x, rate, to)
    assert len(y) == -(-n * to // rate)
    assert abs(np.argmax(y) / to - (n // 2) / rate) <= 1.5 / to
    tone = np.sin(2 * np.pi * 440 * np.arange(n) / rate)
    spectrum = np.abs(np.fft.rfft(resample(tone, rate, to)))
    assert abs(np.argmax(spectrum) * to / len(resample(tone, rate, to)) - 440) < 3


@pytest.mark.parametrize("factor", [2, 3, 6])
@pytest.mark.parametrize("n", [1, 2, 7, 1000])
def test_a_whole_number_ratio_up_is_resample_polys_own_filter(factor, n):
    from scipy.signal import resample_poly

    x = np.random.default_rng(n).standard_normal(n)
    y = resample(x, 8000, 8000 * factor)
    assert y.shape == (n * factor,)
    assert np.allclose(y, resample_poly(x, factor, 1), rtol=0, atol=1e-12)


def test_a_clip_resamples_its_speech_without_importing_scipy_signal():
    """scipy.signal takes ~1.5 CPU s to import: a clip's 8 kHz → 48 kHz must not need it."""
    code = (
        "import sys, numpy as np; from pcm import resample; "
        "resample(np.ones(80), 8000, 48000); print('scipy.signal' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr


def test_resample_refuses_a_rate_of_zero():
    with pytest.raises(ValueError, match="positive"):
        resample(np.zeros(10), 0, 8000)


@pytest.mark.parametrize("to", [16000, 22050])  # a whole-number ratio and another
def test_resample_refuses_frames_of_channels(to):
    with pytest.raises(ValueError, match="mix_down"):
        resample(np.zeros((100, 2)), 8000, to)


def test_to_int16_rounds_and_clips():
    assert np.array_equal(to_int16(np.array([-2.0, 0.5, 2.0])), [-32768, 16384, 32767])
    assert np.array_equal(to_int16(np.array([1.4, 40000.0]), scale=1.0), [1, 32767])


@pytest.mark.parametrize("suffix", [".wav", ".flac", ".ogg", ".opus", ".mp3", ".m4a"])
def test_write_audio_in_each_format_decodes_to_the_same_length(tmp_path, suffix):
    import av

    x = to_int16(_tone())
    write_audio(tmp_path / f"x{suffix}", x, RATE)
    with av.open(str(tmp_path / f"x{suffix}")) as f:
        stream = f.streams.audio[0]
        decoded = np.concatenate([fr.to_ndarray().reshape(-1) for fr in f.decode(audio=0)])
        seconds = len(decoded) / stream.rate
    assert abs(seconds - 1.0) < 0.05
    assert (
        np.max(np.abs(decoded.astype(float) / (32768.0 if decoded.dtype.kind == "i" else 1))) > 0.3
    )


#: The rates speech is written at as AAC (``decface synth -o OUT.m4a``): the Klatt voices' and a
#: Piper model's 22.05 kHz; AAC encodes each at its own rate.  (The clip's 48 kHz track is
#: tests/facesynth/test_clip_writers.py's.)
AAC_RATES = (*SAMPLE_RATES, 22050)


@settings(max_examples=40, deadline=None)
@given(rate=st.sampled_from(AAC_RATES), n=st.integers(1, 40 * 1024))
def test_aac_takes_speech_of_any_length_at_every_rate(tmp_path_factory, rate, n):
    """Any number of samples, some forty AAC frames' worth, at each rate speech is written at,
    makes an .m4a (every frame time-stamped: the muxer refuses none) that decodes to that many
    samples, give or take the last AAC frame of 1024."""
    import av

    path = tmp_path_factory.mktemp("m4a") / "speech.m4a"
    write_audio(path, np.zeros(n, np.int16), rate)
    with av.open(str(path)) as f:
        assert f.streams.audio[0].rate == rate
        decoded = sum(frame.samples for frame in f.decode(audio=0))
    assert n - 1024 < decoded <= n + 1024


def test_an_unknown_suffix_is_refused():
    assert check_suffix("a.MP3") == ".mp3"
    with pytest.raises(AudioFileError, match="unknown audio file type '.xyz'"):
        check_suffix("a.xyz")
