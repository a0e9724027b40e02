"""ttsd.engines: other TTS engines run as commands.  Every bad engine is a real tiny script
(Python, written to tmp_path) that fails, hangs, writes nothing, writes too much or writes
something that is not a WAV file; the presets run the real espeak-ng and flite where they are
installed (scripts/setup.sh --test installs them)."""

from __future__ import annotations

import os
import shlex
import shutil
import sys
import time

import numpy as np
import pytest

from ttsd.engines import (
    PRESETS,
    CommandEngine,
    EngineError,
    expand,
    parse_template,
    prepare,
)

PY = shlex.quote(sys.executable)


def script(tmp_path, name: str, body: str) -> str:
    """A Python script in tmp_path; returns the command that runs it."""
    path = tmp_path / f"{name}.py"
    path.write_text("import sys, os, time, wave, math, struct\n" + body)
    return f"{PY} {shlex.quote(str(path))}"


TONE_WAV = """
def tone(path, rate=16000, seconds=0.5):
    w = wave.open(path, 'wb'); w.setnchannels(1); w.setsampwidth(2); w.setframerate(rate)
    w.writeframes(b''.join(struct.pack('<h', int(8000 * math.sin(i * 0.2)))
                           for i in range(int(rate * seconds))))
    w.close()
"""


def test_a_good_engine_gives_its_samples_and_rate(tmp_path):
    cmd = script(tmp_path, "good", TONE_WAV + "tone(sys.argv[2], rate=22050)\n")
    speech = CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")
    assert speech.sample_rate == 22050 and len(speech.samples) == 11025
    assert speech.samples.dtype == np.int16 and speech.samples.max() > 7000
    assert speech.phones is None


@pytest.mark.parametrize(
    "text",
    [
        "; rm -rf ~",
        "$(touch pwned) `touch pwned2`",
        "-x --help",
        'it\'s "quoted" {out} {text}',
        "many   spaces\tand\nlines",
        "é ü 中文",
    ],
)
def test_the_text_is_one_argument_whatever_it_holds(tmp_path, text):
    cmd = script(
        tmp_path,
        "echo",
        TONE_WAV + "open(sys.argv[3], 'w', encoding='utf-8')"
        ".write(repr(sys.argv[1:]))\ntone(sys.argv[2])\n",
    )
    seen = tmp_path / "argv.txt"
    CommandEngine(f"{cmd} {{text}} {{out}} {shlex.quote(str(seen))}").synthesize(text)
    args = eval(seen.read_text(encoding="utf-8"))  # our own script's repr
    assert args[0] == text and len(args) == 3
    assert not (tmp_path / "pwned").exists()


def test_without_text_placeholder_the_text_comes_on_stdin_and_without_out_wav_on_stdout(tmp_path):
    cmd = script(
        tmp_path,
        "stdio",
        TONE_WAV
        + """
text = sys.stdin.read()
open(sys.argv[1], 'w').write(text)
tone('x.wav', seconds=len(text) / 10)
sys.stdout.buffer.write(open('x.wav', 'rb').read())
""",
    )
    seen = tmp_path / "stdin.txt"
    speech = CommandEngine(f"{cmd} {shlex.quote(str(seen))}").synthesize("0123456789")
    assert seen.read_text() == "0123456789"
    assert len(speech.samples) == 16000  # one second: ten characters


def test_a_failing_engine_says_its_exit_status_and_stderr(tmp_path):
    cmd = script(
        tmp_path,
        "fail",
        "sys.stderr.write('noise\\n' * 500 + 'voice slt not found')\nsys.exit(3)\n",
    )
    with pytest.raises(EngineError) as err:
        CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")
    assert err.value.kind == "failed"
    assert "exit status 3" in err.value.message and "voice slt not found" in err.value.message
    assert len(err.value.message) < 600  # the tail, not all of it


def test_an_engine_killed_by_a_signal_says_so(tmp_path):
    cmd = script(tmp_path, "crash", "import signal; os.kill(os.getpid(), signal.SIGSEGV)\n")
    with pytest.raises(EngineError, match="killed by signal 11"):
        CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")


def test_a_hanging_engine_is_killed_with_its_children(tmp_path):
    pids = tmp_path / "pids"
    cmd = script(
        tmp_path,
        "hang",
        f"""
import subprocess
child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
open({str(pids)!r}, 'w').write(f'{{os.getpid()}} {{child.pid}}')
time.sleep(60)
""",
    )
    engine = CommandEngine(f"{cmd} {{text}} {{out}}", timeout_s=1.5)
    started = time.monotonic()
    with pytest.raises(EngineError) as err:
        engine.synthesize("hello")
    assert err.value.kind == "timeout" and "1.5 s" in err.value.message
    assert time.monotonic() - started < 10
    for pid in map(int, pids.read_text().split()):
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"process {pid} of the hung engine is still running")


def test_an_engine_that_writes_nothing(tmp_path):
    cmd = script(tmp_path, "mute", "pass\n")
    with pytest.raises(EngineError) as err:
        CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")
    assert err.value.kind == "no-output" and "without writing anything" in err.value.message
    with pytest.raises(EngineError, match="standard output"):
        CommandEngine(f"{cmd} {{text}}").synthesize("hello")


@pytest.mark.parametrize(
    "body,match",
    [
        ("open(sys.argv[2], 'w').write('this is not audio at all')\n", "not a WAV file"),
        (
            TONE_WAV + "tone(sys.argv[2]); d = open(sys.argv[2], 'rb').read()\n"
            "open(sys.argv[2], 'wb').write(d[:30])\n",
            "WAV",
        ),
        (TONE_WAV + "tone(sys.argv[2], rate=1000)\n", "sample rate 1000 Hz"),
    ],
)
def test_an_engine_that_writes_the_wrong_format(tmp_path, body, match):
    cmd = script(tmp_path, "garbage", body)
    with pytest.raises(EngineError) as err:
        CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")
    assert err.value.kind == "format" and match in err.value.message
    assert "{out}" in err.value.message or "WAV" in err.value.message
    assert str(tmp_path) not in err.value.message.replace(str(tmp_path / "garbage.py"), "")


@pytest.mark.parametrize("to_stdout", [True, False])
def test_an_engine_that_writes_too_much_is_stopped(tmp_path, to_stdout):
    target = "sys.stdout.buffer" if to_stdout else "open(sys.argv[2], 'wb')"
    cmd = script(
        tmp_path, "flood", f"f = {target}\nwhile True:\n    f.write(b'x' * 65536)\n    f.flush()\n"
    )
    template = f"{cmd} {{text}}" + ("" if to_stdout else " {out}")
    started = time.monotonic()
    with pytest.raises(EngineError) as err:
        CommandEngine(template, max_bytes=1 << 20, timeout_s=20).synthesize("hello")
    assert err.value.kind == "too-large" and time.monotonic() - started < 15


def test_the_engine_runs_in_a_fresh_folder_each_time(tmp_path):
    cmd = script(
        tmp_path,
        "cwd",
        TONE_WAV + "assert not os.listdir('.'), os.listdir('.')\n"
        "open('left-behind', 'w').write('x'); tone(sys.argv[2])\n",
    )
    engine = CommandEngine(f"{cmd} {{text}} {{out}}")
    engine.synthesize("one")
    engine.synthesize("two")  # the first run's file is not there


@pytest.mark.parametrize(
    "spec,match",
    [
        ("", "empty"),
        ("   ", "empty"),
        ("flite -t '{text}", "quotation"),
        ("flite -t {text} -o {output}", r"unknown placeholder \{output\}"),
        ("{text} -o {out}", "program name"),
    ],
)
def test_bad_templates_are_refused_at_once(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_template(spec)


def test_a_missing_program_says_so():
    with pytest.raises(ValueError, match="not installed"):
        CommandEngine("no-such-tts-engine-here {text} {out}")
    with pytest.raises(ValueError, match="time limit"):
        CommandEngine(f"{PY} -c pass", timeout_s=0)


def test_expand_replaces_placeholders_once():
    argv = parse_template("tts --say={text} -o {out} --literal")
    assert expand(argv, "{out} and {text}", "/tmp/x.wav") == [
        "tts",
        "--say={out} and {text}",
        "-o",
        "/tmp/x.wav",
        "--literal",
    ]


def test_text_with_a_nul_is_refused(tmp_path):
    cmd = script(tmp_path, "good", TONE_WAV + "tone(sys.argv[2])\n")
    with pytest.raises(EngineError) as err:
        CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("a\x00b")
    assert err.value.kind == "text"


def test_nothing_to_say_runs_no_engine(tmp_path):
    cmd = script(tmp_path, "fail", "sys.exit(1)\n")
    got = prepare(CommandEngine(f"{cmd} {{text}} {{out}}"), " ... ", 8000)
    assert len(got.samples) == 0 and got.phones == []


def test_an_engine_that_says_nothing_like_the_text_cannot_be_aligned(tmp_path):
    pytest.importorskip("pocketsphinx")
    cmd = script(
        tmp_path,
        "silent",
        """
w = wave.open(sys.argv[2], 'wb'); w.setnchannels(2); w.setsampwidth(2); w.setframerate(16000)
w.writeframes(b'\\x00' * 64000); w.close()
""",
    )
    with pytest.raises(EngineError) as err:
        prepare(CommandEngine(f"{cmd} {{text}} {{out}}"), "Hello there.", 8000)
    assert err.value.kind == "align" and "silent" in err.value.message


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_the_presets_speak_and_are_aligned_to_the_text(preset):
    program = shlex.split(PRESETS[preset])[0]
    if shutil.which(program) is None:
        pytest.skip(f"{program} is not installed (apt-get install {program})")
    pytest.importorskip("pocketsphinx")
    got = prepare(CommandEngine(preset), "Peter bought a map.", 8000)
    assert got.sample_rate == 8000 and len(got.samples) > 4000
    assert got.phones[0].start == 0 and got.phones[-1].end == len(got.samples)
    assert all(a.end == b.start for a, b in zip(got.phones, got.phones[1:], strict=False))
    speech = [p.symbol for p in got.phones if p.symbol != "SI"]
    assert speech[0] == "P"
    assert "M" in speech and speech[-1] == "P"  # "map": the lips close at its start and end
    # the phones cover the sound: the loud part lies within the words
    words = [p for p in got.phones if p.word >= 0]
    loud = np.flatnonzero(np.abs(got.samples.astype(int)) > 3000)
    assert words[0].start <= loud[0] + 800 and loud[-1] <= words[-1].end + 800


def test_the_preset_output_is_a_real_wav():
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (apt-get install espeak-ng)")
    # leading dashes are text to speak, not options (espeak-ng --help writes no WAV)
    speech = CommandEngine("espeak-ng").synthesize("-- dashes first --help")
    assert speech.sample_rate == 22050 and len(speech.samples) > 22050 // 2
    assert np.abs(speech.samples.astype(int)).max() > 2000  # speech, not silence


@pytest.mark.parametrize(
    "rate,dtype,channels",
    [(44100, "int24", 2), (48000, "float32", 1), (11025, "uint8", 3), (96000, "int32", 1)],
)
def test_an_engine_may_write_any_rate_width_and_channel_count(tmp_path, rate, dtype, channels):
    cmd = script(
        tmp_path,
        "formats",
        f"""
import numpy as np
from scipy.io import wavfile
t = np.arange({rate} // 2) / {rate}
x = 0.5 * np.sin(2 * np.pi * 300 * t)
x = np.repeat(x[:, None], {channels}, axis=1)
kind = {dtype!r}
if kind == 'float32':
    wavfile.write(sys.argv[2], {rate}, x.astype(np.float32))
elif kind == 'uint8':
    wavfile.write(sys.argv[2], {rate}, np.rint(x * 127 + 128).astype(np.uint8))
elif kind == 'int32':
    wavfile.write(sys.argv[2], {rate}, np.rint(x * 2 ** 31).astype(np.int32))
else:
    v = np.rint(x * 2 ** 23).astype('<i4').reshape(-1)
    b = np.stack([v & 255, (v >> 8) & 255, (v >> 16) & 255], -1).astype(np.uint8).tobytes()
    w = wave.open(sys.argv[2], 'wb'); w.setnchannels({channels}); w.setsampwidth(3)
    w.setframerate({rate}); w.writeframes(b); w.close()
""",
    )
    speech = CommandEngine(f"{cmd} {{text}} {{out}}").synthesize("hello")
    assert speech.sample_rate == rate and len(speech.samples) == rate // 2
    assert speech.samples.ndim == 1
    assert abs(int(speech.samples.max()) - 16384) < 600
