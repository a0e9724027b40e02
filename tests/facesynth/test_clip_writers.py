"""The clip writers, on synthetic frames and sound (no TTS needed)."""

import av
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from facesynth.clip import frame_times
from facesynth.video import open_writer
from pcm.wav import write_wav

RATE = 8000


def _frames(n, size=(64, 48)):
    w, h = size
    for k in range(n):
        img = np.zeros((h, w, 3), np.uint8)
        img[:, : (k * 5) % w] = (200, 80, 40)
        yield img


def test_mp4_has_h264_video_and_aac_audio_of_the_right_length(tmp_path):
    path = tmp_path / "clip.mp4"
    fps = 30
    tone = (8000 * np.sin(2 * np.pi * 440 * np.arange(RATE) / RATE)).astype(np.int16)
    writer = open_writer(path, (64, 48), fps)
    for frame in _frames(30):
        writer.write(frame)
    writer.close(tone, RATE)
    with av.open(str(path)) as clip:
        video = clip.streams.video[0]
        audio = clip.streams.audio[0]
        assert video.codec_context.name == "h264" and audio.codec_context.name == "aac"
        frames = [f for f in clip.decode(video=0)]
        assert len(frames) == 30
    with av.open(str(path)) as clip:
        pcm = np.concatenate([f.to_ndarray().ravel() for f in clip.decode(audio=0)])
    assert abs(len(pcm) / 48000 - 1.0) < 0.05
    spectrum = np.abs(np.fft.rfft(pcm[:48000]))
    assert abs(np.argmax(spectrum) * 48000 / len(pcm[:48000]) - 440) < 5


#: Every rate a clip's sound comes at: the Klatt voices' rates, the usual recording rates, and
#: the AAC track's own.
CLIP_AUDIO_RATES = (8000, 11025, 16000, 22050, 44100, 48000)


def _decoded_audio_samples(path):
    with av.open(str(path)) as clip:
        return sum(f.samples for f in clip.decode(audio=0))


@settings(max_examples=60, deadline=None)
@given(rate=st.sampled_from(CLIP_AUDIO_RATES), n=st.integers(1, 40 * 1024))
def test_mp4_takes_sound_of_any_length_at_every_rate(tmp_path_factory, rate, n):
    """Any number of samples, up to some forty AAC frames' worth at 8 kHz (more than a hundred
    after resampling), at each rate in use, makes a clip whose sound lasts what was given."""
    path = tmp_path_factory.mktemp("mp4") / "clip.mp4"
    writer = open_writer(path, (16, 16), 30)
    writer.write(np.zeros((16, 16, 3), np.uint8))
    writer.close(np.zeros(n, np.int16), rate)
    want = n * 48000 / rate
    # AAC decodes in whole frames of 1024 samples: the last one padded, or, when only a few
    # samples spill into it, trimmed away by the container's edit list
    assert want - 1024 < _decoded_audio_samples(path) <= want + 1024


@pytest.mark.parametrize("n", [31064, 31072, 31240, 31248])
def test_mp4_lengths_the_muxer_once_refused(tmp_path, n):
    """Lengths (at 8 kHz) whose last AAC frame once carried a time stamp the muxer refused."""
    writer = open_writer(tmp_path / "clip.mp4", (16, 16), 30)
    writer.write(np.zeros((16, 16, 3), np.uint8))
    writer.close(np.zeros(n, np.int16), 8000)
    assert _decoded_audio_samples(tmp_path / "clip.mp4") >= n * 6


def test_mp4_rejects_odd_sizes_and_wrong_frames(tmp_path):
    with pytest.raises(ValueError, match="even"):
        open_writer(tmp_path / "odd.mp4", (63, 48), 30)
    writer = open_writer(tmp_path / "ok.gif", (64, 48), 30)
    with pytest.raises(ValueError, match="uint8"):
        writer.write(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(ValueError, match="unknown output"):
        open_writer(tmp_path / "clip.xyz", (64, 48), 30)


def test_gif_and_png_folder(tmp_path):
    gif = open_writer(tmp_path / "a.gif", (64, 48), 10)
    for frame in _frames(5):
        gif.write(frame)
    gif.close()
    with Image.open(tmp_path / "a.gif") as img:
        assert img.n_frames == 5
    folder = open_writer(tmp_path / "frames", (64, 48), 10)
    for frame in _frames(3):
        folder.write(frame)
    folder.close()
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        "frame_00000.png",
        "frame_00001.png",
        "frame_00002.png",
    ]


def test_wav_round_trip(tmp_path):
    import wave

    x = np.arange(-100, 100, dtype=np.int16)
    write_wav(tmp_path / "x.wav", x, RATE)
    with wave.open(str(tmp_path / "x.wav")) as w:
        assert w.getframerate() == RATE
        assert np.array_equal(np.frombuffer(w.readframes(1000), "<i2"), x)


def test_frame_times_cover_the_audio():
    t = frame_times(2 * RATE + 1, RATE, 30)
    assert len(t) == 61 and t[0] == 0 and t[30] == RATE
    with pytest.raises(ValueError):
        frame_times(100, RATE, 0)


def _x264_setting(path, name):
    """A setting x264 wrote into the clip's bitstream (its options SEI)."""
    import re

    found = re.search(rb"\b" + name.encode() + rb"=(\d+)", path.read_bytes())
    assert found, f"no {name} in {path}"
    return int(found.group(1))


def test_an_mp4_can_be_encoded_in_the_callers_thread_alone(tmp_path):
    path = tmp_path / "one.mp4"
    writer = open_writer(path, (512, 320), 30, encoder_threads=1)
    for frame in _frames(5, (512, 320)):
        writer.write(frame)
    writer.close()
    assert _x264_setting(path, "threads") == 1
    assert _x264_setting(path, "sliced_threads") == 0
    assert _x264_setting(path, "lookahead_threads") == 1


def test_encoder_threads_must_be_a_count(tmp_path):
    with pytest.raises(ValueError, match="encoder_threads"):
        open_writer(tmp_path / "bad.mp4", (64, 48), 30, encoder_threads=-1)
