"""Audio files and sample conversion, one owner for the whole project.

:mod:`pcm.wav` reads any WAV file (8/16/24/32-bit PCM or 32/64-bit float, any rate, any channel
count) as float frames and writes them back; :mod:`pcm.convert` mixes channels down, resamples
(polyphase, exact ratio) and quantizes to int16; :mod:`pcm.encoded` writes the other formats a
file name may ask for (FLAC, Opus in Ogg, MP3, AAC) through PyAV.

Below the audio server, ttsd and the face in the layering: it imports none of the project.
"""

from pcm.convert import mix_down, resample, to_int16
from pcm.wav import AudioFileError, read_wav, write_wav

__all__ = ["AudioFileError", "mix_down", "read_wav", "resample", "to_int16", "write_wav"]
