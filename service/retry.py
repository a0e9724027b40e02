"""Waiting for a service to come up: the first connection, tried again after capped waits
(staying connected after it is :mod:`service.reconnect`)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import TypeVar

import trio

from service.errors import LinkError
from service.reconnect import FIRST_DELAY_S, MAX_DELAY_S, ReconnectPolicy, worth_retrying

T = TypeVar("T")


async def connect_with_retry(
    open_once: Callable[[], Awaitable[T]],
    wait_s: float,
    *,
    first: float = FIRST_DELAY_S,
    cap: float = MAX_DELAY_S,
    on_retry: Callable[[LinkError], None] | None = None,
) -> T:
    """``await open_once()`` until it succeeds, for up to ``wait_s`` seconds (a service
    started at the same time may not listen yet).  A failure :func:`worth_retrying` is tried
    again after a capped backoff; any other, or the last one, is raised."""
    deadline = trio.current_time() + wait_s
    policy = ReconnectPolicy(first, cap)
    while True:
        try:
            return await open_once()
        except LinkError as exc:
            if not worth_retrying(exc) or trio.current_time() + policy.delay_s > deadline:
                raise
            if on_retry is not None:
                on_retry(exc)
        await trio.sleep(policy.after_failure())


__all__ = ["connect_with_retry", "worth_retrying"]
