"""Staying connected: the waits between attempts (a pure policy) and the loop that connects,
runs a session over the live client, notices its loss, waits and connects again.

Every long-lived link of the system runs on it: the face's links to the audio server and to
ttsd, ttsd's own link to the audio server, the web gateway's.  The loop reports each change of
state (:class:`LinkChange`) to the caller, who says what its status lines and logs say;
cancelling the loop (its trio scope) ends it, and the session, at once.
"""

from __future__ import annotations

import enum
from collections.abc import Awaitable, Callable
from contextlib import AbstractAsyncContextManager, AsyncExitStack
from dataclasses import dataclass, field
from typing import Any, NoReturn, TypeVar

import trio

from service.errors import LinkError

T = TypeVar("T")

#: First wait between two attempts, and the longest (seconds).
FIRST_DELAY_S: float = 0.05
MAX_DELAY_S: float = 0.25
#: A session that lasted this long (seconds) was a working link: its loss is a new outage.
SETTLED_S: float = 1.0


@dataclass
class ReconnectPolicy:
    """The waits before each attempt (pure: no clock, no I/O).

    Failed attempts wait ``first_s``, then ``factor`` times longer each time, up to
    ``cap_s``.  A session that lasted ``settled_s`` or more resets the policy, and the first
    attempt after its loss is made at once (the peer may be back already); a session lost
    sooner counts as one more failure (a peer that accepts and drops at once is not hammered).
    """

    first_s: float = FIRST_DELAY_S
    cap_s: float = MAX_DELAY_S
    settled_s: float = SETTLED_S
    factor: float = 2.0
    #: the wait before the next failed attempt is tried again
    delay_s: float = field(init=False)

    def __post_init__(self) -> None:
        if not 0 < self.first_s <= self.cap_s:
            raise ValueError(f"need 0 < first_s <= cap_s, not {self.first_s}, {self.cap_s}")
        if self.factor < 1:
            raise ValueError(f"factor must be at least 1, not {self.factor}")
        self.delay_s = self.first_s

    @property
    def fresh(self) -> bool:
        """True until the first wait since the last reset (a new outage: say so once)."""
        return self.delay_s == self.first_s

    def reset(self) -> None:
        self.delay_s = self.first_s

    def after_failure(self) -> float:
        """An attempt failed: the wait before the next one (and the one after grows)."""
        wait = self.delay_s
        self.delay_s = min(self.cap_s, self.delay_s * self.factor)
        return wait

    def after_session(self, lasted_s: float) -> float:
        """A session of ``lasted_s`` seconds ended: the wait before connecting again."""
        if lasted_s >= self.settled_s:
            self.reset()
            return 0.0
        return self.after_failure()


class LinkState(enum.Enum):
    """What a :class:`LinkChange` reports."""

    #: the first session began
    CONNECTED = "connected"
    #: a later session began (after a loss)
    RECONNECTED = "reconnected"
    #: a session ended: ``error`` says why (None: the peer closed the connection)
    LOST = "lost"
    #: an attempt to connect failed (``error``); the next one follows in ``wait_s``
    FAILED = "failed"


@dataclass(frozen=True)
class LinkChange:
    """One change of a link's state, as :func:`stay_connected` reports it."""

    state: LinkState
    error: Exception | None = None
    #: FAILED: the attempts failed in a row since the last session (1: the first of them)
    failures: int = 0
    #: LOST, FAILED: seconds until the next attempt
    wait_s: float = 0.0


def worth_retrying(exc: BaseException) -> bool:
    """Whether a failed connection may succeed if tried again: nothing answered, or the
    connection was lost, with no reason given (a refusal with a code is for the user)."""
    return getattr(exc, "code", None) is None


async def stay_connected(
    connect: Callable[[], AbstractAsyncContextManager[T]],
    session: Callable[[T], Awaitable[object]],
    *,
    on_change: Callable[[LinkChange], None] | None = None,
    policy: ReconnectPolicy | None = None,
    retry_on: tuple[type[Exception], ...] = (LinkError,),
    first: AbstractAsyncContextManager[T] | None = None,
    first_wait_s: float | None = None,
    task_status: Any = trio.TASK_STATUS_IGNORED,
) -> NoReturn:
    """Connect (``async with connect() as client``), run ``await session(client)`` until it
    ends, and connect again, until cancelled.

    An error of ``retry_on`` while connecting is a failed attempt (tried again after the
    policy's wait); raised by the session, or the session returning, is the link's loss (the
    client is closed, by leaving ``connect()``'s context, after ``on_change`` was told).  Any
    other error ends the loop.  ``first``: a connection already made, used for the first
    session instead of ``connect()``.  ``first_wait_s``: until the first session, a failure
    that is a refusal (:func:`worth_retrying` is false), or one past this many seconds, is
    raised (the user must see it at start); None: keep trying from the start.
    ``task_status.started(client)`` once the first session begins."""
    policy = policy or ReconnectPolicy()
    deadline = None if first_wait_s is None else trio.current_time() + first_wait_s
    pending = first
    sessions = failures = 0

    def tell(change: LinkChange) -> None:
        if on_change is not None:
            on_change(change)

    while True:
        async with AsyncExitStack() as stack:
            opening, pending = (pending if pending is not None else connect()), None
            try:
                client = await stack.enter_async_context(opening)
            except retry_on as exc:
                failures += 1
                wait = policy.after_failure()
                if (
                    sessions == 0
                    and deadline is not None
                    and (not worth_retrying(exc) or trio.current_time() + wait > deadline)
                ):
                    raise
                tell(LinkChange(LinkState.FAILED, exc, failures, wait))
            else:
                failures = 0
                sessions += 1
                tell(LinkChange(LinkState.CONNECTED if sessions == 1 else LinkState.RECONNECTED))
                if sessions == 1:
                    task_status.started(client)
                began = trio.current_time()
                error: Exception | None = None
                try:
                    await session(client)
                except retry_on as exc:
                    error = exc
                wait = policy.after_session(trio.current_time() - began)
                tell(LinkChange(LinkState.LOST, error, 0, wait))
        await trio.sleep(wait)


__all__ = [
    "LinkChange",
    "LinkState",
    "ReconnectPolicy",
    "stay_connected",
    "worth_retrying",
]
