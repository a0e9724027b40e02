"""ttsd.engines: the speaking rate asked for reaches the engine (``{rate}``, ``{stretch}``), and
inline input is taken out of what it reads.  The real runs use espeak-ng and flite where they
are installed (scripts/setup.sh --test installs them)."""

from __future__ import annotations

import shutil

import pytest

from protocol.tts_ops import DEFAULT_RATE_WPM
from ttsd.engines import (
    FLITE_NATIVE_WPM,
    PRESETS,
    CommandEngine,
    engine_input,
    expand,
    ignored_warning,
    parse_template,
    prepare,
)

#: The sentences FLITE_NATIVE_WPM was measured on (words / speech duration).
SENTENCES = [
    "The quick brown fox jumps over the lazy dog while the farmer watches from the fence.",
    "Peter bought a map of the city before he took the early train to the coast.",
    "We will meet at the library on Tuesday afternoon to finish the report together.",
    "Most people who live near the river say that the water rose faster this spring than "
    "last year.",
    "She opened the window, looked at the rain, and decided to stay at home with a good book.",
]


def test_rate_and_stretch_are_substituted():
    argv = parse_template("tts -s {rate} --f={stretch} -o {out} {text}")
    assert expand(argv, "hi {rate}", "/o.wav", 250.4) == [
        "tts",
        "-s",
        "250",
        f"--f={FLITE_NATIVE_WPM / 250.4:.3f}",
        "-o",
        "/o.wav",
        "hi {rate}",  # the text is not expanded again
    ]
    assert expand(argv, "x", "/o.wav")[2] == str(round(DEFAULT_RATE_WPM))
    with pytest.raises(ValueError, match="not positive"):
        expand(argv, "x", "/o.wav", 0)


def _argv(preset: str, rate: float | None) -> tuple[list[str], list[str]]:
    engine = CommandEngine(preset)
    warnings: list[str] = []
    return expand(engine.argv, "Hi.", "/o.wav", engine.engine_rate(rate, warnings)), warnings


@pytest.mark.parametrize(
    "rate,arg,clamped",
    [
        (None, "180", False),
        (120, "120", False),
        (300, "300", False),
        (75, "80", True),
        (600, "450", True),
        (449.6, "450", False),
    ],
)
def test_the_espeak_preset_passes_the_rate_clamped_into_its_range(rate, arg, clamped):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed")
    argv, warnings = _argv("espeak-ng", rate)
    assert argv == ["espeak-ng", "-s", arg, "-w", "/o.wav", "--", "Hi."]
    assert bool(warnings) is clamped
    if clamped:
        assert "80..450" in warnings[0] and f"using {arg}" in warnings[0]


@pytest.mark.parametrize("rate,stretch", [(None, "1.250"), (225, "1.000"), (300, "0.750")])
def test_the_flite_preset_stretches_durations_by_its_native_rate(rate, stretch):
    if shutil.which("flite") is None:
        pytest.skip("flite is not installed")
    argv, warnings = _argv("flite", rate)
    assert argv == ["flite", "--setf", f"duration_stretch={stretch}", "-t", "Hi.", "-o", "/o.wav"]
    assert warnings == []


def test_inline_input_is_taken_out_and_an_early_rate_kept():
    warnings: list[str] = []
    got = engine_input("[:rate 250][:np] Hello [:comma 50]there [hx'ehlow].", warnings)
    assert got.text == "Hello  there  ." and got.rate_wpm == 250.0
    assert got.ignored == {"voice", "pauses", "phonemes"} and warnings == []
    # clamped as DECtalk does, with a warning; a rate after the first words is not kept
    got = engine_input("[:rate 999] Fast. [:rate 100] slow", warnings)
    assert got.rate_wpm == 600.0 and got.ignored == {"rate"}
    assert "using 600" in warnings[0]
    assert engine_input("[:bogus] hi", warnings).text == "hi" and "unknown" in warnings[-1]


class _Fake:
    def __init__(self, uses_rate: bool) -> None:
        self.name, self.uses_rate = "fake", uses_rate


def test_the_warning_names_only_what_does_not_apply():
    assert ignored_warning(_Fake(True), set()) is None
    assert ignored_warning(_Fake(True), {"voice", "pauses"}) == (
        "engine fake speaks in its own voice: voice and pauses do not apply"
    )
    assert ignored_warning(_Fake(False), {"voice", "rate", "pauses"}) == (
        "engine fake speaks in its own voice and rate: voice, rate and pauses do not apply"
    )
    assert "rate after the first words does not apply" in str(
        ignored_warning(_Fake(True), {"rate"})
    )


def test_a_template_without_a_rate_placeholder_keeps_the_rate_warning(tmp_path):
    cmd = "sh -c 'exit 3' {text} {out}"  # never run: the text has no words
    got = prepare(CommandEngine(cmd), "[:rate 200] ...", 8000, rate_wpm=250)
    assert got.warnings == ["engine sh speaks in its own voice and rate: rate does not apply"]
    got = prepare(CommandEngine(cmd), " ... ", 8000)
    assert got.warnings == []


def _seconds(preset: str, rate: float) -> float:
    speech = CommandEngine(preset).synthesize(" ".join(SENTENCES[:2]), rate)
    return len(speech.samples) / speech.sample_rate


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_a_faster_rate_gives_clearly_shorter_speech(preset):
    if shutil.which(preset) is None:
        pytest.skip(f"{preset} is not installed (apt-get install {preset})")
    slow, fast = _seconds(preset, 120), _seconds(preset, 300)
    assert slow > 3.0
    assert fast / slow < 0.75, (slow, fast)  # 120/300 = 0.4 if the engine followed exactly


def test_an_inline_rate_before_the_words_sets_the_engine_rate_and_is_not_read_aloud():
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed")
    pytest.importorskip("pocketsphinx")
    engine = CommandEngine("espeak-ng")
    plain = prepare(engine, SENTENCES[1], 8000, rate_wpm=120)
    fast = prepare(engine, "[:rate 300] " + SENTENCES[1], 8000, rate_wpm=120)
    assert len(fast.samples) / len(plain.samples) < 0.75
    assert fast.warnings == [] and fast.transcript == plain.transcript  # no "colon rate"
