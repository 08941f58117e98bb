#!/usr/bin/env python3
"""Draw delivery probability against distance for each loss model, from a real run.

Each point is the delivered share of N messages sent a -> b through the model (the
same CommSystem the server runs) with b at that distance.  Writes docs/radio-delivery.png
(``--out`` to change it).  ``--quick`` uses few messages (the test suite's mode).
Needs matplotlib: ``pip install 'commserver[plot]'``.

    python scripts/plot_radio.py
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import figures

from commserver.core import CommSystem, Kind

OUT = Path(__file__).resolve().parent.parent / "docs" / "radio-delivery.png"
Setup = Callable[[CommSystem], object]  # a lambda's value is ignored


def thesis(system: CommSystem, range_limit: float, probability: float) -> None:
    """The thesis's own model: a range and a delivery probability."""
    system.set_range(range_limit)
    system.set_delivery_prob(probability)


MODELS: dict[str, Setup] = {
    "thesis: range 500, probability 80": lambda s: thesis(s, 500, 80),
    "ramp 200 -> 600": lambda s: s.set_radio_params("ramp", {"full_range": 200, "zero_range": 600}),
    "log-distance, threshold -90 dBm": lambda s: s.set_radio_params(
        "path_loss", {"kind": "log_distance"}
    ),
    "log-distance + 6 dB shadowing, threshold": lambda s: s.set_radio_params(
        "path_loss", {"kind": "log_distance", "shadowing_sigma_db": 6}
    ),
    "log-distance, logistic (-92 dBm, 2 dB)": lambda s: (
        s.set_radio_params("path_loss", {"kind": "log_distance"}),
        s.set_radio_params("reception", {"kind": "logistic", "width_db": 2}),
    ),
    "log-distance, BER QPSK (64-byte content)": lambda s: (
        s.set_radio_params("path_loss", {"kind": "log_distance"}),
        s.set_radio_params("reception", {"kind": "ber_qpsk", "noise_floor_dbm": -95}),
    ),
}
CONTENT = b"x" * 64


def delivered_share(setup: Setup, distance: float, count: int, seed: int = 1) -> float:
    """The share of ``count`` messages a -> b delivered with b at ``distance``."""
    system = CommSystem(seed=seed, queue_limit=count + 1)
    system.register("a", 7)
    system.register("b", 7)
    system.update_geometry([["a", "b", distance]])
    setup(system)
    for _ in range(count):
        system.send("a", Kind.P2P, "b", CONTENT)
    return len(system.take_due("b")) / count


def curves(count: int, distances: list[float]) -> dict[str, list[float]]:
    """Every model's delivered share at each distance."""
    return {
        name: [delivered_share(setup, d, count) for d in distances]
        for name, setup in MODELS.items()
    }


def draw(data: dict[str, list[float]], distances: list[float], count: int, out: Path) -> None:
    """The figure: one line per model."""
    plt = figures.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for name, shares in data.items():
        ax.plot(distances, shares, marker=".", linewidth=1.2, label=name)
    ax.set_xlabel("distance (environment units; metres for path loss)")
    ax.set_ylabel("delivered share")
    ax.set_title(f"commserver radio models: delivery vs distance ({count} messages per point)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    figures.save(fig, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few messages, few distances")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    count = 40 if args.quick else 500
    step = 100.0 if args.quick else 20.0
    distances = [step * i for i in range(1, int(900 / step) + 1)]
    draw(curves(count, distances), distances, count, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
