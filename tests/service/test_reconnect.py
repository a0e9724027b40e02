"""service.reconnect: the backoff policy (pure) and the stay-connected loop (on trio's mock
clock, with a fake service whose connections the test opens, fails and drops)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import pytest
import trio
import trio.testing

from service.errors import ConnectionLost, Refused, Unreachable
from service.reconnect import LinkChange, LinkState, ReconnectPolicy, stay_connected


def test_failed_attempts_wait_longer_each_time_up_to_the_cap():
    policy = ReconnectPolicy(first_s=0.1, cap_s=0.5)
    assert policy.fresh
    assert [policy.after_failure() for _ in range(5)] == [0.1, 0.2, 0.4, 0.5, 0.5]
    assert not policy.fresh
    policy.reset()
    assert policy.fresh and policy.after_failure() == 0.1


def test_a_session_that_lasted_resets_and_the_next_attempt_is_at_once():
    policy = ReconnectPolicy(first_s=0.1, cap_s=1.0, settled_s=2.0)
    for _ in range(3):
        policy.after_failure()
    assert policy.after_session(5.0) == 0.0
    assert policy.fresh and policy.after_failure() == 0.1


def test_a_session_lost_at_once_counts_as_a_failure():
    policy = ReconnectPolicy(first_s=0.1, cap_s=1.0, settled_s=2.0)
    assert [policy.after_session(0.01) for _ in range(3)] == [0.1, 0.2, 0.4]


@pytest.mark.parametrize(("first", "cap", "factor"), [(0, 1, 2), (2, 1, 2), (0.1, 1, 0.5)])
def test_a_policy_that_cannot_work_is_refused(first, cap, factor):
    with pytest.raises(ValueError):
        ReconnectPolicy(first_s=first, cap_s=cap, factor=factor)


class FakeService:
    """Connections that fail while ``down``; a session runs until the test drops it."""

    def __init__(self) -> None:
        self.down = 0  # how many attempts fail
        self.refuse = False
        self.attempts: list[float] = []
        self.open = 0
        self.closed = 0
        self.drop = trio.Event()

    @asynccontextmanager
    async def connect(self) -> AsyncIterator[int]:
        self.attempts.append(trio.current_time())
        if self.refuse:
            raise Refused("BadAccess", "not you")
        if self.down:
            self.down -= 1
            raise Unreachable(None, "nothing listens")
        self.open += 1
        try:
            yield self.open
        finally:
            self.closed += 1

    async def session(self, n: int) -> None:
        await self.drop.wait()
        self.drop = trio.Event()
        raise ConnectionLost(None, f"session {n} lost")


def test_the_loop_reconnects_reports_each_change_and_closes_each_client():
    service = FakeService()
    changes: list[LinkChange] = []
    policy = ReconnectPolicy(first_s=0.1, cap_s=0.4, settled_s=1.0)

    async def main() -> int:
        async with trio.open_nursery() as nursery:
            first = await nursery.start(
                lambda task_status: stay_connected(
                    service.connect,
                    service.session,
                    on_change=changes.append,
                    policy=policy,
                    task_status=task_status,
                )
            )
            await trio.sleep(5)  # a session that lasted
            service.down = 3
            service.drop.set()
            await trio.sleep(0.75)  # three failed attempts: 0 + 0.1 + 0.2 + 0.4 s
            assert service.open == 2
            service.drop.set()  # lost soon after connecting: waits like one more failure
            await trio.sleep(0.05)
            assert service.open == 2
            await trio.sleep(5)
            nursery.cancel_scope.cancel()
        return first

    first = trio.run(main, clock=trio.testing.MockClock(autojump_threshold=0))
    states = [c.state for c in changes]
    assert first == 1
    assert states == [
        LinkState.CONNECTED,
        LinkState.LOST,
        LinkState.FAILED,
        LinkState.FAILED,
        LinkState.FAILED,
        LinkState.RECONNECTED,
        LinkState.LOST,
        LinkState.RECONNECTED,
    ]
    lost = changes[1]
    assert isinstance(lost.error, ConnectionLost) and lost.wait_s == 0.0
    assert [c.failures for c in changes[2:5]] == [1, 2, 3]
    assert [c.wait_s for c in changes[2:5]] == [0.1, 0.2, 0.4]
    gaps = [b - a for a, b in zip(service.attempts[1:], service.attempts[2:], strict=False)]
    assert gaps[:3] == pytest.approx([0.1, 0.2, 0.4])
    assert changes[6].wait_s == 0.4  # the short session did not reset the policy
    # every client was closed: the two lost ones and the one cancelled
    assert service.closed == service.open == 3


def test_a_clean_end_is_a_loss_without_error():
    service = FakeService()
    changes: list[LinkChange] = []

    async def quick(n: int) -> None:
        await trio.sleep(2)

    async def main() -> None:
        with trio.move_on_after(3):
            await stay_connected(service.connect, quick, on_change=changes.append)

    trio.run(main, clock=trio.testing.MockClock(autojump_threshold=0))
    assert [c.state for c in changes] == [
        LinkState.CONNECTED,
        LinkState.LOST,
        LinkState.RECONNECTED,
    ]
    assert changes[1].error is None


def test_before_the_first_session_a_refusal_or_the_deadline_is_raised():
    service = FakeService()
    service.refuse = True

    async def run(wait: float | None) -> None:
        await stay_connected(service.connect, service.session, first_wait_s=wait)

    with pytest.raises(Refused):
        trio.run(run, 10.0, clock=trio.testing.MockClock(autojump_threshold=0))
    service.refuse = False
    service.down = 1000
    started = len(service.attempts)
    with pytest.raises(Unreachable):
        trio.run(run, 2.0, clock=trio.testing.MockClock(autojump_threshold=0))
    assert 5 < len(service.attempts) - started < 20  # tried for about 2 s, at the cap's pace


def test_without_a_deadline_a_refusal_is_reported_and_tried_again():
    service = FakeService()
    service.refuse = True
    changes: list[LinkChange] = []

    async def main() -> None:
        with trio.move_on_after(1):
            await stay_connected(service.connect, service.session, on_change=changes.append)

    trio.run(main, clock=trio.testing.MockClock(autojump_threshold=0))
    assert len(changes) > 3 and all(c.state is LinkState.FAILED for c in changes)
    assert isinstance(changes[0].error, Refused)


def test_a_connection_already_made_is_the_first_session():
    service = FakeService()
    given: list[int] = []

    @asynccontextmanager
    async def made() -> AsyncIterator[int]:
        yield 99

    async def session(n: int) -> None:
        given.append(n)
        raise ConnectionLost(None, "gone")

    async def main() -> None:
        with trio.move_on_after(0.5):
            await stay_connected(service.connect, session, first=made())

    trio.run(main, clock=trio.testing.MockClock(autojump_threshold=0))
    assert given[:2] == [99, 1]


def test_an_error_the_loop_does_not_retry_ends_it():
    service = FakeService()

    async def broken(n: int) -> None:
        raise KeyError("a bug")

    async def main() -> None:
        await stay_connected(service.connect, broken)

    with pytest.raises(KeyError):
        trio.run(main, clock=trio.testing.MockClock(autojump_threshold=0))
    assert service.closed == 1
