"""The connection budget's rules, over plain slots (no sockets)."""

from __future__ import annotations

from service.budget import ConnectionBudget, Limits


def _budget(**limits: int) -> tuple[ConnectionBudget, list[str]]:
    return ConnectionBudget(Limits(**limits)), []


def _admit(
    budget: ConnectionBudget,
    dropped: list[str],
    name: str,
    peer: str = "10.0.0.1",
    local: bool = False,
):
    return budget.admit(peer, local, lambda: dropped.append(name))


def test_a_full_pending_budget_drops_the_oldest_never_the_newcomer():
    budget, dropped = _budget(max_pending=3, max_pending_per_peer=3)
    slots = [_admit(budget, dropped, f"idle{i}", peer=f"10.0.0.{i}") for i in range(3)]
    newcomer = _admit(budget, dropped, "new", peer="10.0.0.9")
    assert dropped == ["idle0"] and budget.pending == 3 and budget.dropped == 1
    assert slots[0].state == "released" and newcomer.state == "pending"
    assert budget.establish(newcomer) is None and budget.established == 1
    assert budget.pending == 2


def test_one_peer_drops_its_own_oldest_first():
    budget, dropped = _budget(max_pending=10, max_pending_per_peer=2)
    other = _admit(budget, dropped, "other", peer="10.0.0.2")
    _admit(budget, dropped, "a0")
    _admit(budget, dropped, "a1")
    _admit(budget, dropped, "a2")  # the peer's third: its oldest goes, not the other peer's
    assert dropped == ["a0"] and other.state == "pending"


def test_established_limits_in_all_and_per_remote_host():
    budget, dropped = _budget(
        max_connections=4, max_per_peer=2, max_pending=10, max_pending_per_peer=10
    )
    a = [_admit(budget, dropped, f"a{i}") for i in range(3)]
    assert budget.establish(a[0]) is None and budget.establish(a[1]) is None
    why = budget.establish(a[2])
    assert why is not None and "10.0.0.1" in why and "2 per host" in why
    assert a[2].state == "released" and budget.established == 2
    local = [_admit(budget, dropped, f"l{i}", peer="127.0.0.1", local=True) for i in range(3)]
    assert budget.establish(local[0]) is None and budget.establish(local[1]) is None  # 4 in all
    why = budget.establish(local[2])
    assert why is not None and "too many connections (the limit is 4)" in why
    budget.release(a[0])
    budget.release(a[0])  # twice is harmless
    assert budget.established == 3
    b = _admit(budget, dropped, "b")
    assert budget.establish(b) is None  # a slot of the host came free
    assert dropped == []


def test_releasing_a_pending_slot_frees_it_for_its_peer():
    budget, dropped = _budget(max_pending=2, max_pending_per_peer=1)
    first = _admit(budget, dropped, "first")
    budget.release(first)
    _admit(budget, dropped, "second")
    assert dropped == [] and budget.pending == 1


def test_loopback_connections_are_held_to_the_total_only():
    budget, dropped = _budget(max_pending=4, max_pending_per_peer=1)
    for i in range(4):
        _admit(budget, dropped, f"l{i}", peer="127.0.0.1", local=True)
    assert dropped == [] and budget.pending == 4
    _admit(budget, dropped, "l4", peer="127.0.0.1", local=True)
    assert dropped == ["l0"]


def test_connecting_retries_only_what_may_pass():
    import trio

    from service.errors import Refused, Unreachable
    from service.retry import connect_with_retry

    async def main():
        tries = []

        async def flaky():
            tries.append(1)
            if len(tries) < 3:
                raise Unreachable(None, "not yet")
            return "up"

        got = await connect_with_retry(flaky, 5.0, first=0.001)

        async def refused():
            tries.append(1)
            raise Refused("BadAccess", "no")

        before = len(tries)
        try:
            await connect_with_retry(refused, 5.0)
        except Refused:
            pass
        return got, len(tries) - before

    got, refused_tries = trio.run(main)
    assert got == "up" and refused_tries == 1
