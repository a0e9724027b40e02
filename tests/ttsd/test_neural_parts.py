"""Where a neural voice cuts a sentence into the pieces it speaks one at a time (pure)."""

from __future__ import annotations

from ttsd.neural_parts import LEAST_PHONEMES, MOST_PHONEMES, cut_sentence, next_limit

# espeak-ng's IPA as Piper reads it (code points), from joe's own phonemizer
CHECK = list("plˈiːz tʃˈɛk ðə ɹɪzˈʌlts bᵻfˌɔːɹ ðə mˈiːɾɪŋ stˈɑːɹts.")
STORMS = list("wˌɛn stˈɔːɹmz ɹˈoʊld ɪn fɹʌmðə wˈɛst, hiː stˈeɪd ɐwˈeɪk ʌntˈɪl dˈɔːn.")


def _joined(parts) -> list[str]:
    out: list[str] = []
    for p in parts:
        if out:
            out.append(" ")
        out += p.phonemes
    return out


def test_a_short_sentence_is_one_piece():
    hi = list("hˈaɪ ðˈɛɹ.")
    assert [p.phonemes for p in cut_sentence(hi, 24)] == [hi]
    assert not cut_sentence(hi, 24)[0].joins_before and not cut_sentence(hi, 24)[0].joins_after


def test_the_first_piece_is_short_and_cut_at_a_word_boundary_before_a_voiceless_onset():
    parts = cut_sentence(CHECK, 24)
    assert _joined(parts) == CHECK  # nothing lost, the spaces cut at included
    # "please" is too short to stand alone; "check the | results" would split a phrase after
    # the unstressed "the": the longest seam after a stressed word
    assert "".join(parts[0].phonemes) == "plˈiːz tʃˈɛk ðə ɹɪzˈʌlts"
    assert "".join(cut_sentence(CHECK, 20)[0].phonemes) == "plˈiːz tʃˈɛk"
    # a seam before a voiceless onset beats a longer piece: "the big dog | sat" beats
    # "the big dog sat | on"
    dog = list("ðə bˈɪɡ dˈɑːɡ sˈæt ɒn ɐ mˈæt.")
    assert "".join(cut_sentence(dog, 20)[0].phonemes) == "ðə bˈɪɡ dˈɑːɡ"
    assert [p.joins_before for p in parts] == [False] + [True] * (len(parts) - 1)
    assert [p.joins_after for p in parts] == [True] * (len(parts) - 1) + [False]


def test_a_phrase_end_is_preferred_and_later_pieces_grow():
    parts = cut_sentence(STORMS, 40)
    assert "".join(parts[0].phonemes).endswith("wˈɛst,")  # after the comma
    assert _joined(parts) == STORMS
    sizes = [len(p.phonemes) for p in parts]
    assert all(b <= min(MOST_PHONEMES, 2 * a) for a, b in zip(sizes, sizes[1:], strict=False))


def test_pieces_are_bounded_and_never_tiny():
    long = list(" ".join(["ðə bˈɪɡ dˈɑːɡ"] * 30) + ".")
    parts = cut_sentence(long, 24)
    assert _joined(parts) == long
    assert max(len(p.phonemes) for p in parts) <= MOST_PHONEMES
    assert min(len(p.phonemes) for p in parts) >= LEAST_PHONEMES
    assert len(parts[0].phonemes) <= 24
    # a rest shorter than LEAST stays with its piece
    tail = list("ðə bˈɪɡ dˈɑːɡ ænd ɐ kˈæt ænd ɐ dˈɑːɡ ɐ bˈɛd ɐ kˈaʊ hˈiː.")
    assert all(len(p.phonemes) >= LEAST_PHONEMES for p in cut_sentence(tail, 10))


def test_a_word_longer_than_the_limit_is_cut_after_it():
    word = list("ˌænɾɪdˌɪsɛstˌæblɪʃmˈɛntɛɹɪənˌɪzəm ɪz lˈɔŋ.")
    parts = cut_sentence(word, 10)
    assert "".join(parts[0].phonemes) == "ˌænɾɪdˌɪsɛstˌæblɪʃmˈɛntɛɹɪənˌɪzəm"
    assert next_limit(parts[0]) == min(MOST_PHONEMES, 2 * len(parts[0].phonemes))
