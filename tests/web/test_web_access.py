"""A page from another host must prove the token: played from a network namespace this test
makes (tests/netns.py: ``ip netns`` + a veth pair with addresses of its own), never this
machine's address."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import pytest

from bench.rig.processes import ROOT, decface_env
from tests.netns import Peer, peer_namespace
from tests.web.web_rig import web_system


@pytest.fixture(scope="module")
def peer() -> Iterator[Peer]:
    with peer_namespace() as made:
        yield made


def _from_peer(peer: Peer, port: int, token: str | None) -> dict:
    client = [sys.executable, str(ROOT / "tests/web/ws_client.py")]
    res = subprocess.run(
        peer.command([*client, peer.host_address, str(port), token or "-"]),
        capture_output=True,
        text=True,
        timeout=60,
        env=decface_env(),
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_a_page_from_another_host_needs_the_token(peer, tmp_path):
    token = tmp_path / "token.txt"
    token.write_text("s3cret-for-the-test\n")
    with web_system(
        tmp_path,
        "--allow",
        f"{peer.address}/32",
        "--token-file",
        str(token),
        web_host=peer.host_address,
    ) as system:
        port = system.ports[2]
        refused = _from_peer(peer, port, None)
        assert refused["types"] == ["challenge"]
        assert refused["close"][0] == 1008 and "token" in refused["close"][1]
        wrong = _from_peer(peer, port, "not-the-token")
        assert wrong["close"][0] == 1008 and "token" in wrong["close"][1]
        admitted = _from_peer(peer, port, "s3cret-for-the-test")
        assert admitted["types"][:2] == ["challenge", "hello"] and admitted["poses"] >= 1
