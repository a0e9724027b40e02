"""``decface web``: serve the face to web browsers (see :mod:`facesynth.web.gateway`)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from audioserver.address import parse_server
from facesynth.cli_args import add_link_arguments, add_look_arguments, start_command
from facesynth.cli_fit import add_face_arguments
from facesynth.web.messages import WEB_DEFAULT_PORT as WEB_PORT
from service.address import parse_listen
from service.cli import client_tls_from_args
from service.tokens import read_token

if TYPE_CHECKING:
    from facesynth.web.gateway import WebConfig


def add_web_arguments(p: argparse.ArgumentParser) -> None:
    """The gateway's own flags (``decface web``; ``decface up --web`` passes them through)."""
    p.add_argument(
        "--allow",
        metavar="CIDR",
        action="append",
        default=[],
        help="also admit pages from this address or network (repeatable); they must prove "
        "the token",
    )
    p.add_argument(
        "--token-file",
        metavar="F",
        default=None,
        help="the token non-loopback pages must prove (challenge-response: it never travels; "
        "open the page as https://HOST:PORT/#token=TOKEN or type it in), also given to the "
        "daemons (default: $DECFACE_TOKEN_FILE)",
    )
    p.add_argument("--tls-cert", metavar="CERT.pem", default=None, help="serve https and wss")
    p.add_argument("--tls-key", metavar="KEY.pem", default=None, help="the key of --tls-cert")
    p.add_argument(
        "--origin",
        action="append",
        default=[],
        metavar="URL",
        help="also accept links from pages of this origin (e.g. https://example.org)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``decface web`` to the ``decface`` parser."""
    p = sub.add_parser(
        "web",
        help="the face in a web browser, synchronized to the audio server's clock",
        description="Serve the talking face as a web page with a WebSocket link to the audio "
        "server and ttsd: open http://127.0.0.1:8080/ (the page estimates its clock's offset "
        "to the device clock and draws each frame for the device time it is on screen).",
    )
    p.add_argument(
        "--listen",
        metavar="HOST:PORT",
        default=None,
        help=f"where to serve the page (default 127.0.0.1:{WEB_PORT})",
    )
    add_link_arguments(p)
    add_look_arguments(p)
    add_web_arguments(p)
    add_face_arguments(p)
    p.add_argument("-v", "--verbose", action="store_true", help="log what the gateway does")
    p.set_defaults(handler=run_web_command)


def config_from_args(args: argparse.Namespace, face: object = None) -> WebConfig:
    """A :class:`~facesynth.web.gateway.WebConfig` from the flags (ValueError if bad)."""
    from facesynth.web.gateway import WebConfig
    from service.access import parse_networks
    from ttsd.client import parse_address as parse_ttsd

    if args.tls_key and not args.tls_cert:
        raise ValueError("--tls-key needs --tls-cert")
    parse_networks(args.allow)
    listen = parse_listen(args.listen or "", default_port=WEB_PORT)
    token = read_token(args.token_file)
    if args.allow and token is None:
        raise ValueError("--allow admits other hosts: give them a token to prove (--token-file)")
    return WebConfig(
        listen=listen,
        server=parse_server(args.server),
        ttsd=parse_ttsd(args.ttsd),
        token=token,
        tls=client_tls_from_args(args),
        device=args.device,
        allow=tuple(args.allow),
        tls_cert=args.tls_cert,
        tls_key=args.tls_key,
        origins=tuple(args.origin),
        face=face,  # type: ignore[arg-type]
        trajectory=args.trajectory,
        expression=args.expression,
    )


def run_web_command(args: argparse.Namespace) -> int:
    """``decface web``."""
    config, status = start_command(args, "web", config_from_args)
    if config is None:
        return status
    import trio

    from audioserver.client_base import AudioServerError
    from facesynth.web.gateway import serve_web
    from ttsd.client import TtsError

    async def main() -> None:
        async with trio.open_nursery() as nursery:
            gateway = await nursery.start(serve_web, config)
            scheme = "https" if config.tls_cert else "http"
            host = config.listen[0]
            host = f"[{host}]" if ":" in host else host
            print(
                f"decface web: open {scheme}://{host}:{gateway.port}/",
                file=sys.stderr,
                flush=True,
            )

    try:
        trio.run(main)
    except (AudioServerError, TtsError, OSError) as exc:
        print(f"decface web: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0
