#!/usr/bin/env python3
"""commserver against ns-3 3.37: delivered share vs distance, from a real run.

ns-3's points are tests/core/data/ns3_wifi_a_6mbps.csv (scripts/validate-ns3 makes it).
commserver's are a real run: for each point, N messages of the payload's size sent
a -> b through a CommSystem loaded with the shipped ``wifi-a-6mbps`` profile (gate on or
off, Nakagami m = 1 or none), b at that distance; beside it the model's expected share
(core/radio/curves.py) and, for contrast, today's other kinds at ns-3's noise floor.

    python scripts/plot_ns3.py            # writes docs/realism.png
    python scripts/plot_ns3.py --report   # and prints the comparison table (Markdown)
    python scripts/plot_ns3.py --quick    # 300 messages a point (the suite's mode)

Needs matplotlib (``pip install 'commserver[plot]'``) to draw; ``--no-plot`` skips it.
"""

from __future__ import annotations

import argparse
import csv
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from commserver import profiles
from commserver.core import CommSystem, Kind
from commserver.core.params import Value
from commserver.core.radio import curves, phy

ROOT = Path(__file__).resolve().parent.parent
TABLE = ROOT / "tests" / "core" / "data" / "ns3_wifi_a_6mbps.csv"
OUT = ROOT / "docs" / "realism.png"
PROFILE = "wifi-a-6mbps"
SEED = 1


def profile(gate: bool, fading: str) -> dict[str, Any]:
    """The shipped wifi-a-6mbps profile, with the gate and the fading of one scenario."""
    text = profiles.text(PROFILE)
    assert text is not None
    radio: dict[str, Any] = tomllib.loads(text)["radio"]
    radio["reception"]["preamble_detection"] = gate
    if fading == "nakagami1":
        radio["path_loss"]["fading"] = "nakagami"
        radio["path_loss"]["nakagami_m"] = 1.0
    return radio


def values(radio: Mapping[str, Mapping[str, Value]]) -> dict[str, Value]:
    """Every parameter's value under a profile of system-wide model tables."""
    return curves.resolved(radio)


def run_share(radio: Mapping[str, Any], distance: float, payload: int, count: int) -> float:
    """A real run: the share of ``count`` ``payload``-byte messages a -> b delivered."""
    system = CommSystem(seed=SEED, queue_limit=count + 1)
    system.register("a", 7)
    system.register("b", 7)
    system.update_geometry([["a", "b", distance]])
    system.load_radio_profile(radio)
    content = bytes(payload)
    for _ in range(count):
        system.send("a", Kind.P2P, "b", content)
    system.advance(system.tick + 1)
    return len(system.take_due("b")) / count


def compare(table: Path, count: int) -> list[dict[str, Any]]:
    """One row per ns-3 point: ns-3's share, commserver's expected share and its run."""
    out = []
    with table.open() as f:
        for row in csv.DictReader(f):
            radio = profile(row["gate"] == "on", row["fading"])
            distance, payload = float(row["distance_m"]), int(row["payload_bytes"])
            ns3 = int(row["received"]) / int(row["sent"])
            expected = curves.share(values(radio), distance, payload)
            run = run_share(radio, distance, payload, count)
            out.append(
                {
                    "gate": row["gate"],
                    "fading": row["fading"],
                    "payload": payload,
                    "distance": distance,
                    "ns3": ns3,
                    "expected": expected,
                    "run": run,
                }
            )
    return out


def report(rows: list[dict[str, Any]], count: int) -> str:
    """The comparison as a Markdown table, and each scenario's largest gap."""
    lines = [
        f"| gate | fading | payload (B) | distance (m) | ns-3 | commserver expected "
        f"| commserver run ({count}) | expected - ns-3 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['gate']} | {r['fading']} | {r['payload']} | {r['distance']:g} | {r['ns3']:.4f} "
        f"| {r['expected']:.4f} | {r['run']:.4f} | {r['expected'] - r['ns3']:+.4f} |"
        for r in rows
    ]
    lines.append("")
    for gate in ("on", "off"):
        for fading in ("none", "nakagami1"):
            gaps = [
                abs(r["expected"] - r["ns3"])
                for r in rows
                if (r["gate"], r["fading"]) == (gate, fading)
            ]
            runs = [
                abs(r["run"] - r["ns3"]) for r in rows if (r["gate"], r["fading"]) == (gate, fading)
            ]
            if gaps:
                lines.append(
                    f"- gate {gate}, fading {fading}: {len(gaps)} points, largest gap "
                    f"{max(gaps):.4f} (expected), {max(runs):.4f} (run)"
                )
    return "\n".join(lines)


def contrast(distance: float, payload: int) -> dict[str, float]:
    """Today's other kinds on the same path loss, at ns-3's noise floor (-93.97 dBm)."""
    noise = phy.noise_floor_dbm(20e6, 7.0)
    base = profile(False, "none")
    path_loss = base["path_loss"]
    kinds: dict[str, dict[str, Value]] = {
        "threshold at -82 dBm": {"kind": "threshold", "sensitivity_dbm": -82.0},
        "subt_qpsk (ber_qpsk)": {"kind": "subt_qpsk", "noise_floor_dbm": noise},
    }
    return {
        name: curves.share(values({"path_loss": path_loss, "reception": rx}), distance, payload)
        for name, rx in kinds.items()
    }


def draw(rows: list[dict[str, Any]], count: int, out: Path) -> None:
    """Two panels: the NIST curves without the gate; the gate and Nakagami m = 1."""
    import figures

    plt = figures.pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8), dpi=110)
    colours = {32: "tab:blue", 64: "tab:orange", 256: "tab:green", 1024: "tab:red"}
    panels = ((left, (("off", "none"),)), (right, (("on", "none"), ("on", "nakagami1"))))
    for ax, scenarios in panels:
        for gate, fading in scenarios:
            for payload, colour in colours.items():
                points = sorted(
                    (r["distance"], r["ns3"], r["run"])
                    for r in rows
                    if (r["gate"], r["fading"], r["payload"]) == (gate, fading, payload)
                )
                if not points:
                    continue
                ds = [p[0] for p in points]
                style = "--" if fading == "nakagami1" else "-"
                tag = f"{payload} B" + (", Nakagami m=1" if fading == "nakagami1" else "")
                ax.plot(ds, [p[1] for p in points], "o", color=colour, markersize=4, mfc="none")
                ax.plot(ds, [p[2] for p in points], style, color=colour, label=f"commserver {tag}")
        ax.set_xlabel("distance (m)")
        ax.set_ylabel("delivered share")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    grid = [60.0 + 1.0 * i for i in range(81)]
    for name, style in (("subt_qpsk (ber_qpsk)", ":"),):
        for payload in (64, 1024):
            ys = [contrast(d, payload)[name] for d in grid]
            left.plot(grid, ys, style, color=colours[payload], label=f"{name}, {payload} B")
    left.set_title("802.11a 6 Mb/s, no preamble gate: ns-3 (o) vs commserver wifi_ofdm")
    right.set_title("with ns-3's default gate (-82 dBm), and Nakagami m = 1")
    left.legend(fontsize=7, loc="lower left")
    right.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"ns-3 3.37 (10,000 datagrams a point) vs a commserver run ({count} a point)")
    figures.save(fig, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", type=Path, default=TABLE, help="ns-3's delivered shares")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--quick", action="store_true", help="300 messages a point")
    parser.add_argument("--report", action="store_true", help="print the comparison table")
    parser.add_argument("--no-plot", action="store_true", help="skip the figure")
    args = parser.parse_args()
    count = 300 if args.quick else 4000
    rows = compare(args.table, count)
    if args.report:
        print(report(rows, count))
    if not args.no_plot:
        draw(rows, count, args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
