"""Two robots at a fixed distance, and ways to read what the radio did to N copies."""

from __future__ import annotations

import math

from commserver.core import CommSystem, Copy, Kind, Reason
from commserver.core.outcomes import Dropped, Outcome

SIGMAS = 4.0  # every bound below is 4 standard errors: a fixed seed never flakes, and
# even a fresh seed would fail a correct model with probability ~6e-5


def pair_system(distance: float, seed: int = 11, *, metadata: bool = True) -> CommSystem:
    """Robots a and b at ``distance``; metadata on so copies carry their rx power."""
    system = CommSystem(seed=seed, queue_limit=100_000)
    system.register("a", 7)
    system.register("b", 7)
    system.update_geometry([["a", "b", distance]])
    if metadata:
        system.enable_metadata()
    return system


def send_many(system: CommSystem, count: int, content: object = "x") -> list[Copy]:
    """Send ``count`` p2p messages a -> b in one tick; return what b receives."""
    for _ in range(count):
        system.send("a", Kind.P2P, "b", content)
    system.advance(system.tick + 10_000)
    return system.take_due("b")


def drops(system: CommSystem) -> dict[str, int]:
    """The copies dropped so far, by reason."""
    copies = system.snapshot_stats()["copies"]
    assert isinstance(copies, dict)
    dropped = copies["dropped"]
    assert isinstance(dropped, dict)
    return dropped


def binomial_bound(p: float, n: int) -> float:
    """SIGMAS standard errors of a share estimated from n Bernoulli(p) trials."""
    return SIGMAS * math.sqrt(p * (1 - p) / n)


def dropped_records(system: CommSystem) -> list[Dropped]:
    """Attach a sink that keeps the Dropped records (returns the list it fills)."""
    kept: list[Dropped] = []

    def keep(outcome: Outcome) -> None:
        if isinstance(outcome, Dropped):
            kept.append(outcome)

    system.attach_sink(keep)
    return kept


__all__ = ["Reason"]
