"""Same seed, same calls: same deliveries; loss draws do not depend on interleaving."""

from __future__ import annotations

import random

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind

SENDERS = ["a", "b", "c"]
RECEIVERS = ["a", "b", "c", "d", "e"]


def streams() -> dict[str, list[tuple[Kind, str]]]:
    """Per-sender message streams: broadcasts and p2p to fixed receivers."""
    plan: dict[str, list[tuple[Kind, str]]] = {}
    for sender in SENDERS:
        rng = random.Random(sender)
        plan[sender] = [
            (Kind.BROADCAST, BROADCAST_ADDRESS)
            if rng.random() < 0.5
            else (Kind.P2P, rng.choice([r for r in RECEIVERS if r != sender]))
            for _ in range(300)
        ]
    return plan


def run(seed: int, order: list[str]) -> dict[str, list[tuple[str, int, int]]]:
    """Feed the streams in the given sender order; receiver -> sorted deliveries."""
    system = CommSystem(seed=seed)
    for name in RECEIVERS:
        system.register(name, 3)
    system.set_delivery_prob(50)
    positions = dict.fromkeys(SENDERS, 0)
    plan = streams()
    for sender in order:
        kind, to = plan[sender][positions[sender]]
        system.send(sender, kind, to, positions[sender])
        positions[sender] += 1
    return {
        name: sorted((c.sender, c.message.seq, c.message.content) for c in system.take_due(name))  # type: ignore[misc]
        for name in RECEIVERS
    }


def round_robin() -> list[str]:
    return [s for _ in range(300) for s in SENDERS]


def shuffled(seed: int) -> list[str]:
    order = round_robin()
    random.Random(seed).shuffle(order)
    return order


def test_same_seed_same_calls_same_deliveries() -> None:
    assert run(42, round_robin()) == run(42, round_robin())


def test_different_seed_gives_different_deliveries() -> None:
    assert run(42, round_robin()) != run(43, round_robin())


def test_interleaving_does_not_change_who_gets_what() -> None:
    assert run(42, round_robin()) == run(42, shuffled(99))


def test_delivery_sequence_is_identical_per_receiver_for_identical_calls() -> None:
    def sequence(seed: int) -> list[tuple[str, object]]:
        system = CommSystem(seed=seed)
        for name in ("a", "b", "c"):
            system.register(name, 3)
        system.set_delivery_prob(60)
        out = []
        for i in range(200):
            system.set_robot_delay("a", "b", i % 3)
            system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, i)
            system.advance(system.tick + 1)
            out += [(name, c.message.content) for name in ("b", "c") for c in system.take_due(name)]
        return out

    assert sequence(5) == sequence(5)
