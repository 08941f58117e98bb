"""Same seed, same calls: same deliveries; loss draws do not depend on interleaving."""

from __future__ import annotations

import random

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.core.outcomes import Dropped, Outcome
from tests.core.invariants import identities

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


def every_model_on(system: CommSystem) -> None:
    """Every radio v2 model switched on, at several scopes, plus an obstruction."""
    system.set_radio_params("ramp", {"full_range": 20, "zero_range": 60})
    system.set_radio_params(
        "path_loss",
        {"kind": "log_distance", "shadowing_sigma_db": 4, "coherence_ticks": 0},
    )
    system.set_radio_params("path_loss", {"coherence_ticks": 3}, "pair", "a", "b")
    system.set_radio_params("reception", {"kind": "logistic", "midpoint_dbm": -70})
    system.set_radio_params("reception", {"kind": "ber_qpsk"}, "link", "c", "d")
    system.set_radio_params("burst_loss", {"p": 0.1, "r": 0.3})
    system.set_radio_params("duplication", {"prob": 0.4})
    system.set_radio_params("propagation", {"speed": 7})
    system.set_radio_params("jitter", {"amount": 2, "kind": "normal"})
    system.set_radio_params("jitter", {"amount": 3}, "robot", "b")
    system.set_radio_params("jitter", {"order": "reorder"}, "link", "a", "c")
    system.set_radio_params("reorder", {"prob": 0.2, "gap": 2})
    positions: dict[str, object] = {
        n: [float(7 * i), float(i * i)] for i, n in enumerate(RECEIVERS)
    }
    system.update_geometry(
        positions=positions,
        obstructions=[
            {"a": "a", "b": "e", "blocked": True, "directed": True},
            {"a": "b", "b": "c", "extra_loss_db": 6.0},
        ],
    )


def run_radio(seed: int, order: list[str]) -> dict[str, list[tuple[object, ...]]]:
    """As ``run``, every model on; with received ticks and duplicates kept."""
    system = CommSystem(seed=seed)
    for name in RECEIVERS:
        system.register(name, 3)
    system.set_delivery_prob(90)
    every_model_on(system)
    positions = dict.fromkeys(SENDERS, 0)
    plan = streams()
    for sender in order:
        kind, to = plan[sender][positions[sender]]
        system.send(sender, kind, to, positions[sender])
        positions[sender] += 1
    system.advance(10_000)
    return {
        name: sorted(
            (c.sender, c.message.seq, c.received_tick, c.meta is not None and c.meta.duplicate)
            for c in system.take_due(name)
        )
        for name in RECEIVERS
    }


def test_every_model_on_same_seed_same_deliveries() -> None:
    first = run_radio(42, round_robin())
    assert first == run_radio(42, round_robin())
    assert first != run_radio(43, round_robin())
    assert sum(map(len, first.values())) > 100  # the radio let enough through to compare


def test_every_model_on_interleaving_does_not_change_who_gets_what_when() -> None:
    assert run_radio(42, round_robin()) == run_radio(42, shuffled(99))
    assert run_radio(42, round_robin()) == run_radio(42, shuffled(7))


def test_turning_a_model_on_never_shifts_another_models_draws() -> None:
    """The thesis's loss draw decides the same copies with or without duplication on."""

    def lost(duplication: float) -> set[tuple[str, int, str]]:
        system = CommSystem(seed=9)
        for name in RECEIVERS:
            system.register(name, 3)
        system.set_delivery_prob(50)
        system.set_link_stats(True)
        if duplication:
            system.set_radio_params("duplication", {"prob": duplication})
        kept: set[tuple[str, int, str]] = set()

        def keep(outcome: Outcome) -> None:
            if isinstance(outcome, Dropped) and outcome.reason is Reason.LOST:
                kept.add((outcome.sender, outcome.seq, outcome.receiver))

        system.attach_sink(keep)
        for i in range(300):
            system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, i)
        return kept

    assert lost(0.0) == lost(2.5)
    assert lost(0.0)


def run_medium(
    seed: int, shuffle: int | None
) -> tuple[dict[str, list[tuple[object, ...]]], CommSystem]:
    """Every channel model and the whole medium on; 60 ticks, each sender sending 0-4
    messages a tick from its own stream, the senders' frames interleaved in a different
    order each tick when ``shuffle`` is given.  receiver -> deliveries, in delivery order."""
    system = CommSystem(seed=seed, queue_limit=50)
    for name in RECEIVERS:
        system.register(name, 3)
    system.set_delivery_prob(90)
    every_model_on(system)
    system.set_medium_params("bandwidth", {"tx_bits_per_tick": 20, "queue_messages": 4})
    system.set_medium_params("bandwidth", {"overflow": "drop_oldest"}, "robot", "b")
    system.set_medium_params("rx_capacity", {"rx_bits_per_tick": 8}, "robot", "d")
    system.set_medium_params("contention", {"model": "collision", "capture_margin_db": 3.0})
    system.set_medium_params("contention", {"half_duplex": True}, "robot", "c")
    system.set_medium_params("expiry", {"ttl_ticks": 12})
    plan, positions = streams(), dict.fromkeys(SENDERS, 0)
    counts = random.Random(seed)
    got: dict[str, list[tuple[object, ...]]] = {name: [] for name in RECEIVERS}
    for tick in range(1, 61):
        order = [s for s in SENDERS for _ in range(counts.randrange(5))]
        if shuffle is not None:
            random.Random(shuffle * 1000 + tick).shuffle(order)
        for sender in order:
            kind, to = plan[sender][positions[sender]]
            system.send(sender, kind, to, positions[sender])
            positions[sender] += 1
        for name in system.advance(tick):
            got[name] += [(c.sender, c.message.seq, c.received_tick) for c in system.take_due(name)]
    assert identities(system)[0]
    return got, system


def test_medium_on_interleaving_does_not_change_who_gets_what_when_in_what_order() -> None:
    first, system = run_medium(42, None)
    assert first == run_medium(42, 3)[0]
    assert first == run_medium(42, 11)[0]
    assert sum(map(len, first.values())) > 50  # enough got through to compare
    assert first != run_medium(43, None)[0]
    dropped, rejected = system.stats.dropped, system.stats.rejected  # every model did something
    medium = (Reason.COLLISION, Reason.HALF_DUPLEX, Reason.RX_OVERLOAD, Reason.EXPIRED)
    assert all(dropped[r] for r in medium), dropped
    assert rejected[Reason.TX_QUEUE_FULL], rejected
