"""What the page shows, judged from its pixels: a screenshot of the face at a moment the page's
own frame log says is the middle of a vowel has the mouth open (the dark interior between the
lips), one in a bilabial closure (B, M, P) has it shut."""

from __future__ import annotations

import io

import numpy as np
import pytest

from facesynth.face import FaceModel
from tests.web.web_rig import chromium, web_system

#: A slow sentence of long vowels and closures (at 75 wpm: 11 s, vowels ~0.5 s, closures ~0.2 s).
TEXT = "Bob may map a mop. " * 3
WPM = 75
#: Apertures (the lips' gap, in the face's frame; ~20 at its widest) the frame log counts as
#: the middle of a vowel and as shut.
OPEN_APERTURE = 12.0
SHUT_APERTURE = 1.0
#: A pixel darker than this (8-bit luma) is the mouth's interior showing.
DARK_LUMA = 70
#: Waits, in the page, until a frame it draws shows the utterance with the lips' aperture on
#: the wanted side of the bound, and holds the face there (no frame drawn after it): the
#: screenshot then shows exactly that frame.  Resolves with that frame's log entry, or with null
#: once a frame shows the utterance over (on a loaded machine a screenshot can take longer than
#: the rest of the speech).
HOLD_WHEN_JS = """([utt, above, bound]) => new Promise((resolve) => {
  const poll = () => {
    const log = window.decface.frameLog();
    const f = log[log.length - 1];
    if (f && f.utterance === utt && (above ? f.aperture > bound : f.aperture < bound)) {
      window.decface.hold(true);
      resolve({ ...f, count: log.length });
    } else if (f && f.utterance !== utt) resolve(null);
    else requestAnimationFrame(poll);
  };
  requestAnimationFrame(poll);
})"""
#: Says TEXT and resolves with its utterance's number once a frame shows it, null if none does
#: within a minute (the say's own answer comes once ttsd has queued the whole text: at this
#: pace, near its end).
SAY_JS = """([t, r, before]) => new Promise((resolve) => {
  window.decface.say(t, {voice: 'paul', rate: r});
  setTimeout(() => resolve(null), 60000);
  const poll = () => {
    const f = window.decface.frameLog().at(-1);
    if (f && f.utterance !== null && !before.includes(f.utterance)) resolve(f.utterance);
    else requestAnimationFrame(poll);
  };
  requestAnimationFrame(poll);
})"""
#: Utterances the four screenshots may take at most.
MAX_UTTERANCES = 4


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    with web_system(tmp_path_factory.mktemp("web-shot")) as s:
        yield s


def _mouth_box() -> tuple[float, float, float, float]:
    """The mouth interior's box in the face's frame (x0, y0, x1, y1), a little widened: where
    an open mouth shows dark."""
    mesh = FaceModel.load().mesh
    pts = mesh.nodes[np.unique(mesh.triangles[mesh.layers["interior"]])]
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    return x0 - 6, y0 - 12, x1 + 6, y1 + 14


def _dark_pixels(png: bytes, frame: tuple[int, int]) -> int:
    """Dark pixels in the mouth's box of a screenshot of the face's canvas."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float64)
    sy, sx = img.shape[0] / frame[1], img.shape[1] / frame[0]
    x0, y0, x1, y1 = _mouth_box()
    region = img[int(y0 * sy) : int(y1 * sy) + 1, int(x0 * sx) : int(x1 * sx) + 1]
    return int((region < DARK_LUMA).sum())


def test_a_screenshot_shows_the_mouth_open_on_a_vowel_and_shut_on_b_m_p(system, tmp_path) -> None:
    frame = FaceModel.load().mesh.frame_size
    with chromium() as browser:
        page = browser.new_page()
        page.goto(system.url + "?audio=server")
        page.evaluate("window.decface.ready")
        said = [page.evaluate(SAY_JS, [TEXT, WPM, []])]
        assert said[0] is not None, "no frame showed the utterance"
        dark: dict[bool, list[int]] = {True: [], False: []}
        for above, bound in ((True, OPEN_APERTURE), (False, SHUT_APERTURE)) * 2:
            while (shown := page.evaluate(HOLD_WHEN_JS, [said[-1], above, bound])) is None:
                # the utterance ended before such a frame was drawn: the next one, then
                assert len(said) < MAX_UTTERANCES, f"no frame with aperture {above, bound}"
                said.append(page.evaluate(SAY_JS, [TEXT, WPM, said]))
                assert said[-1] is not None, "no frame showed the next utterance"
            png = page.locator("#face").screenshot()
            # nothing was drawn since: the screenshot is of the frame the log describes
            assert page.evaluate("window.decface.hold(false)") == shown["count"]
            dark[above].append(_dark_pixels(png, frame))
            (tmp_path / f"{'open' if above else 'shut'}-{len(dark[above])}.png").write_bytes(png)
    # open: the interior shows dark between the lips; shut: the lips cover it
    assert min(dark[True]) > 100, dark
    assert max(dark[False]) < 0.2 * min(dark[True]), dark
