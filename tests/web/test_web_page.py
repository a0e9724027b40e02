"""``decface web`` in a real browser (headless Chromium) and on the wire: the page connects,
speaks, its mouth follows the utterance on the device clock; bad messages close only their own
link; a restarted ttsd is followed by itself."""

from __future__ import annotations

import json
import time

import pytest

from facesynth.web.lead import AdaptiveLead
from tests.web.web_rig import chromium, web_system
from tests.web.ws_client import talk


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    with web_system(tmp_path_factory.mktemp("web")) as s:
        yield s


def _port(system) -> int:
    return system.ports[2]


def test_a_loopback_link_is_admitted_without_a_token_and_gets_poses(system):
    out = talk("127.0.0.1", _port(system), send=['{"op": "ping", "id": 1, "t": 5}'])
    assert out["types"][0] == "hello" and out["poses"] >= 1
    pong = out["replies"][0]
    assert pong["type"] == "pong" and pong["t"] == 5 and pong["rate"] == 8000


def test_a_link_from_a_foreign_origin_is_refused(system):
    out = talk("127.0.0.1", _port(system), origin="http://evil.example")
    assert out["close"][0] == 1008 and "origin" in out["close"][1]
    ok = talk("127.0.0.1", _port(system), origin=f"http://127.0.0.1:{_port(system)}")
    assert ok["types"][0] == "hello"


def test_the_gateway_speaks_tls_with_the_daemons_flags(system, tmp_path):
    """--tls-cert/--tls-key: the page and its link over https and wss (a second gateway on the
    same daemons)."""
    import ssl
    import urllib.request

    from bench.rig.processes import spawn_decface, wait_for_log
    from tests.service.tls_certs import make_certs

    certs = make_certs(tmp_path)
    audio, tts, _ = system.ports
    log = tmp_path / "web-tls.log"
    argv = ["web", "--listen", "127.0.0.1:0", "--server", f"127.0.0.1:{audio}"]
    argv += ["--ttsd", f"127.0.0.1:{tts}", "--tls-cert", certs["cert"], "--tls-key", certs["key"]]
    proc = spawn_decface(argv, log)
    try:
        url = wait_for_log(log, r"decface web: open (https://\S+)", proc, timeout=60).group(1)
        ctx = ssl.create_default_context(cafile=certs["ca"])
        with urllib.request.urlopen(url, context=ctx, timeout=30) as res:
            assert b"decface" in res.read().lower()
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        out = talk("127.0.0.1", port, ca=certs["ca"])
        assert out["types"][0] == "hello" and out["poses"] >= 1
    finally:
        proc.kill()
        proc.wait(timeout=10)


@pytest.mark.parametrize(
    "bad, code, why",
    [
        ("not json", 1008, "not JSON"),
        ('{"op": "say", "id": 1, "text": 5}', 1008, "wrong type"),
        ('{"op": "say", "id": 1, "text": "' + "a" * 70000 + '"}', 1009, "limit"),
        ('{"op": "heard", "heard": 5, "underrun": 0}', 1008, "no sound device"),
        ('{"op": "audio", "id": 1, "rate": 5}', 1008, "rate must be"),
    ],
)
def test_a_malformed_message_closes_that_link_only_with_the_reason(system, bad, code, why):
    out = talk("127.0.0.1", _port(system), send=[bad])
    assert out["close"][0] == code and why in out["close"][1]
    assert talk("127.0.0.1", _port(system))["types"][0] == "hello"  # the gateway serves on


def test_a_browser_mode_link_gets_its_own_device_and_its_sound(system):
    out = talk("127.0.0.1", _port(system), send=['{"op": "audio", "id": 1, "rate": 16000}'])
    opened = out["replies"][0]
    assert opened["type"] == "audio" and opened["device"] >= 1 and opened["rate"] == 16000
    # the adaptive lead starts short (what the link needs is measured from the page's reports)
    assert opened["lead_frames"] == round(AdaptiveLead.initial_ms(None) * 16)
    assert out["sound"] >= 1  # a binary message of the device's samples (its first lead)


@pytest.mark.long
def test_a_hundred_hostile_links_leave_the_gateway_serving_others(system):
    """100 links, 50 at a time, each sending hostile messages: each is closed at its first one
    with the reason, and a well-behaved page's link still gets its hello, poses and pong."""
    from concurrent.futures import ThreadPoolExecutor

    hostile = ["{", '{"op": 1}', '{"op": "say"}', "[]", '{"op": "ping", "id": "x", "t": 0}']

    def one(i: int) -> dict:
        return talk("127.0.0.1", _port(system), send=hostile, timeout=60)

    with ThreadPoolExecutor(50) as pool:
        outs = list(pool.map(one, range(100)))
    assert all(o["close"] is not None and o["close"][0] == 1008 for o in outs)
    ok = talk("127.0.0.1", _port(system), send=['{"op": "ping", "id": 9, "t": 1}'])
    assert ok["types"][0] == "hello" and ok["replies"][0]["type"] == "pong"


@pytest.mark.long
def test_the_page_speaks_and_its_mouth_follows_the_utterance(system):
    with chromium() as browser:
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(system.url)
        page.evaluate("window.decface.ready")
        assert "connected" in page.inner_text("#status")
        said = page.evaluate("window.decface.say('Bob may map a mop.', {voice: 'paul', rate: 180})")
        utt = said["utterance"]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            log = page.evaluate("window.decface.frameLog()")
            mine = [f for f in log if f["utterance"] == utt]
            if mine and log[-1]["utterance"] is None and log[-1]["time_ms"] > mine[-1]["time_ms"]:
                break
            time.sleep(0.2)
        assert mine, "no frame showed the utterance"
        local = [f["local_s"] for f in mine]
        assert all(b >= a for a, b in zip(local, local[1:], strict=False))  # the clock's order
        assert 0 <= local[0] < 0.5 and local[-1] <= said["frames"] / 8000 + 0.05
        apertures = [f["aperture"] for f in mine]
        assert max(apertures) > 8.0  # open on the vowels
        assert min(apertures) < 2.0  # closed on B, M, P
        assert not errors
        # a screenshot shows the face (not a blank canvas)
        png = page.locator("#face").screenshot()
        assert len(png) > 20000
        # where each frame's time went: every stage timed, each frame counted
        stats = page.evaluate("window.decface.frameStats()")
        assert stats["frames"] > 10 and page.evaluate("window.decface.frameCount()") >= len(log)
        assert set(stats["stages"]) == {"clock", "pose", "draw", "log", "poses"}
        assert all(v["mean_ms"] is not None and v["mean_ms"] >= 0 for v in stats["stages"].values())
        assert stats["gap_ms"]["median"] > 0
        # the Canvas 2D fallback draws the same face
        flat = browser.new_page()
        flat.on("pageerror", lambda e: errors.append(str(e)))
        flat.goto(system.url + "?render=2d")
        flat.evaluate("window.decface.ready")
        assert "canvas2d" in flat.inner_text("#status")
        assert len(flat.locator("#face").screenshot()) > 20000
        assert not errors


def test_twenty_links_at_once_each_speak_their_own_text(system):
    """Twenty pages' links at once (on the wire: twenty browsers would need more CPU than a
    test may take): each text is spoken once and each link gets its own answer."""
    from concurrent.futures import ThreadPoolExecutor

    def one(i: int) -> dict:
        say = json.dumps({"op": "say", "id": 100 + i, "text": f"Page {i} speaks.", "rate": 450})
        return talk("127.0.0.1", _port(system), send=[say], timeout=90)

    with ThreadPoolExecutor(20) as pool:
        outs = list(pool.map(one, range(20)))
    replies = [o["replies"][0] for o in outs]
    assert [r["id"] for r in replies] == [100 + i for i in range(20)]
    assert all(r["type"] == "said" for r in replies)
    assert len({r["utterance"] for r in replies}) == 20


@pytest.mark.long
def test_the_page_follows_a_restarted_ttsd_by_itself(system):
    with chromium() as browser:
        page = browser.new_page()
        page.goto(system.url)
        page.evaluate("window.decface.ready")
        system.kill("ttsd")
        system.start("ttsd")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                again = page.evaluate("window.decface.say('Back again.')")
                break
            except Exception:  # noqa: BLE001 - ttsd not yet reconnected: the page says so
                time.sleep(0.5)
        else:
            pytest.fail("the page did not follow the restarted ttsd")
        assert again["type"] == "said"
