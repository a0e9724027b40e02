"""``decface up --listen HOST --token-file F --tls-cert C --tls-key K``: what its children are
given (the token file, never the token) and the bad input refused as a usage error before
anything starts.  Running it: tests/e2e/test_up_remote.py."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from decface import up_run
from decface.up import main, register
from decface.up_run import commands

SECRET = "correct-horse-battery-staple"


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return parser.parse_args(["up", *argv])


@pytest.fixture
def token(tmp_path: Path) -> str:
    path = tmp_path / "token"
    path.write_text(SECRET + "\n")
    return str(path)


def _flag(argv: list[str], flag: str) -> str:
    return argv[argv.index(flag) + 1]


def test_the_children_get_the_token_file_and_listen_host_but_never_the_token(token):
    args = _args("--listen", "0.0.0.0", "--token-file", token)
    cmds = {name: argv for name, argv, _ in commands(args)}
    assert not any(SECRET in arg for argv in cmds.values() for arg in argv)
    for name in ("audio server", "ttsd", "face"):
        assert _flag(cmds[name], "--token-file") == token, cmds[name]
    assert _flag(cmds["audio server"], "--listen").startswith("0.0.0.0:")
    assert _flag(cmds["ttsd"], "--listen").startswith("0.0.0.0:")
    # a wildcard address is listened on; the children connect over loopback
    assert _flag(cmds["ttsd"], "--audioserver").startswith("127.0.0.1:")
    assert _flag(cmds["face"], "--ttsd").startswith("127.0.0.1:")


def test_a_specific_host_is_admitted_by_the_daemons_up_connects_from(token):
    args = _args("--listen", "192.0.2.7", "--token-file", token, "--allow", "10.0.0.0/8")
    cmds = {name: argv for name, argv, _ in commands(args)}
    for name in ("audio server", "ttsd"):
        argv = cmds[name]
        allowed = [argv[i + 1] for i, a in enumerate(argv) if a == "--allow"]
        assert allowed == ["10.0.0.0/8", "192.0.2.7"], argv
    assert _flag(cmds["face"], "--server").startswith("192.0.2.7:")


def test_tls_serves_the_certificate_and_the_clients_trust_it(tmp_path, token):
    from tests.service.tls_certs import make_self_signed

    pem = make_self_signed(tmp_path)
    args = _args("--token-file", token, "--tls-cert", pem["cert"], "--tls-key", pem["key"])
    cmds = {name: argv for name, argv, _ in commands(args)}
    for name in ("audio server", "ttsd"):
        assert _flag(cmds[name], "--tls-cert") == pem["cert"]
        assert _flag(cmds[name], "--tls-key") == pem["key"]
    assert _flag(cmds["ttsd"], "--audio-tls-ca") == pem["cert"]
    assert _flag(cmds["face"], "--tls-ca") == pem["cert"]
    assert "--tls-cert" not in cmds["face"]


def test_plain_up_is_unchanged():
    cmds = {name: argv for name, argv, _ in commands(_args())}
    for argv in cmds.values():
        assert not {"--token-file", "--allow", "--tls-cert", "--tls-ca"} & set(argv), argv
    assert _flag(cmds["audio server"], "--listen") == "127.0.0.1:1411"


def _bad(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    from tests.service.tls_certs import make_self_signed

    pem = make_self_signed(tmp_path)
    empty = tmp_path / "empty"
    empty.write_text("\n")
    return {
        "missing token file": (["--token-file", str(tmp_path / "nope")], "cannot read it"),
        "empty token file": (["--token-file", str(empty)], "the file is empty"),
        "cert without a key": (["--tls-cert", pem["cert"]], "cannot load them"),
        "key without a cert": (["--tls-key", pem["key"]], "--tls-key needs --tls-cert"),
        "remote host, no token": (["--listen", "0.0.0.0"], "give --token-file"),
        "a port in --listen": (["--listen", "127.0.0.1:99"], "give only the host"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing token file",
        "empty token file",
        "cert without a key",
        "key without a cert",
        "remote host, no token",
        "a port in --listen",
    ],
)
def test_bad_input_is_a_usage_error_and_starts_nothing(tmp_path, monkeypatch, capsys, case):
    argv, why = _bad(tmp_path)[case]

    def no_start(*a: object, **kw: object) -> None:
        raise AssertionError("decface up started something")

    monkeypatch.setattr(up_run, "Supervisor", no_start)
    monkeypatch.setattr(up_run, "port_plan", no_start)
    with pytest.raises(SystemExit) as exited:
        main(["--headless", "--device", "loopback", *argv])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert "decface up: error:" in err and why in err, err
