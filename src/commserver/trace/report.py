"""``commserver trace report FILE --out DIR``: PNG figures and one self-contained HTML page.

Figures (matplotlib, the ``plot`` extra): delivery ratio against distance (binned,
with the configured model's curve when one is on: the delivered share of probe
messages through a core configured as the run ended), latency in ticks, drops by
reason over time, the per-link delivery ratio as a heat map, messages and deliveries
per tick.  ``index.html`` embeds every image (base64), so it can be mailed alone.
"""

from __future__ import annotations

import base64
import html
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from commserver.core import CommSystem, Kind
from commserver.trace.analysis import Tables
from commserver.trace.replay import Record, apply, build_core

PROBES = 200  # messages per distance for the model's curve


def model_curve(records: Sequence[Record], distances: list[float]) -> list[float] | None:
    """The system-wide model's delivered share at each distance, or None when no loss
    model is on: a fresh core with the header's configuration and the run's ops."""
    ops = [r for r in records if r["type"] == "op" and not r.get("failed")]
    probe = build_core(records[0])
    for op in ops:
        apply(probe, op)
    if not (probe.radio.active or probe.system.delivery_prob is not None or probe.system.range):
        return None
    return [_share(records, ops, d) for d in distances]


def _share(records: Sequence[Record], ops: list[Record], distance: float) -> float:
    core: CommSystem = build_core({**records[0], "limits": {"queue_limit": PROBES + 1}})
    for op in ops:
        apply(core, op)
    core.register("probe-sender", 7)
    core.register("probe-receiver", 7)
    core.update_geometry([["probe-sender", "probe-receiver", distance]])
    for _ in range(PROBES):
        core.send("probe-sender", Kind.P2P, "probe-receiver", bytes(16))
    core.advance(core.tick + 1_000_000)  # past any delay the model adds
    return len({c.message.seq for c in core.take_due("probe-receiver")}) / PROBES


def _figure(draw: Callable[[Any], None], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=100)
    draw(ax)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _ratio_by_distance(t: Tables, records: Sequence[Record]) -> Callable[[Any], None]:
    rows = [c for c in t.copies if c["distance"] is not None]
    top = max((c["distance"] for c in rows), default=1.0) or 1.0
    width = top / 20
    made: Counter[int] = Counter(int(c["distance"] // width) for c in rows)
    got: Counter[int] = Counter(
        int(c["distance"] // width) for c in rows if c["outcome"] == "delivered"
    )
    bins = sorted(made)
    centres = [(b + 0.5) * width for b in bins]
    curve = model_curve(records, centres) if centres else None

    def draw(ax: Any) -> None:
        ax.bar(centres, [got[b] / made[b] for b in bins], width=width * 0.9, label="this run")
        if curve is not None:
            ax.plot(centres, curve, color="black", marker=".", label="configured model")
        ax.set_xlabel("distance at send time")
        ax.set_ylabel("delivered share of copies")
        ax.set_ylim(0, 1.05)
        ax.legend()

    return draw


def _latency(t: Tables, _records: Sequence[Record]) -> Callable[[Any], None]:
    latencies = [c["latency"] for c in t.copies if c["outcome"] == "delivered"]

    def draw(ax: Any) -> None:
        top = max(latencies, default=0)
        ax.hist(latencies, bins=range(0, top + 2), align="left", rwidth=0.9)
        ax.set_xlabel("latency (ticks from send to delivery)")
        ax.set_ylabel("copies")

    return draw


def _drops_over_time(t: Tables, _records: Sequence[Record]) -> Callable[[Any], None]:
    by_reason: dict[str, Counter[int]] = defaultdict(Counter)
    for c in t.copies:
        if c["outcome"] == "dropped":
            by_reason[c["reason"]][c["sent_tick"]] += 1
    ticks = sorted({r["tick"] for r in t.ticks})

    def draw(ax: Any) -> None:
        if by_reason:
            series = [[by_reason[r][k] for k in ticks] for r in sorted(by_reason)]
            ax.stackplot(ticks, series, labels=sorted(by_reason), step="mid")
            ax.legend(fontsize=8, loc="upper left")
        ax.set_xlabel("tick")
        ax.set_ylabel("copies dropped")

    return draw


def _link_matrix(t: Tables, _records: Sequence[Record]) -> Callable[[Any], None]:
    names = sorted({c["sender"] for c in t.copies} | {c["receiver"] for c in t.copies})
    index = {n: i for i, n in enumerate(names)}
    made: Counter[tuple[int, int]] = Counter()
    got: Counter[tuple[int, int]] = Counter()
    for c in t.copies:
        key = (index[c["sender"]], index[c["receiver"]])
        made[key] += 1
        got[key] += c["outcome"] == "delivered"
    nan = float("nan")
    matrix = [
        [got[(s, r)] / made[(s, r)] if made[(s, r)] else nan for r in range(len(names))]
        for s in range(len(names))
    ]

    def draw(ax: Any) -> None:
        image = ax.imshow(matrix, vmin=0, vmax=1, cmap="viridis")
        ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_xlabel("receiver")
        ax.set_ylabel("sender")
        ax.figure.colorbar(image, ax=ax, label="delivered share")

    return draw


def _per_tick(t: Tables, _records: Sequence[Record]) -> Callable[[Any], None]:
    def draw(ax: Any) -> None:
        ticks = [r["tick"] for r in t.ticks]
        ax.plot(ticks, [r["messages"] for r in t.ticks], label="messages sent")
        ax.plot(ticks, [r["delivered"] for r in t.ticks], label="copies delivered")
        ax.set_xlabel("tick")
        ax.set_ylabel("per tick")
        ax.legend()

    return draw


FIGURES = (
    ("delivery-vs-distance", "Delivery ratio against distance", _ratio_by_distance),
    ("latency", "Latency in ticks", _latency),
    ("drops-by-reason", "Drops by reason over time", _drops_over_time),
    ("link-matrix", "Per-link delivery ratio", _link_matrix),
    ("per-tick", "Messages and deliveries per tick", _per_tick),
)


def write_report(t: Tables, records: Sequence[Record], out: Path) -> list[Path]:
    """Every figure as a PNG in ``out``, and ``index.html`` embedding them."""
    out.mkdir(parents=True, exist_ok=True)
    pngs = []
    for name, title, make in FIGURES:
        draw = make(t, records)
        pngs.append((title, _figure(draw, out / f"{name}.png", title)))
    page = out / "index.html"
    page.write_text(_html(t, pngs))
    return [p for _, p in pngs] + [page]


def _html(t: Tables, pngs: list[tuple[str, Path]]) -> str:
    header = t.header
    summary = html.escape(
        f"seed {header['seed']}, created {header.get('created', '?')}, "
        f"{len(t.messages)} messages, {len(t.copies)} copies, "
        f"{sum(c['outcome'] == 'delivered' for c in t.copies)} delivered"
    )
    images = "\n".join(
        f"<h2>{html.escape(title)}</h2>\n<img alt='{html.escape(title)}' "
        f"src='data:image/png;base64,{base64.b64encode(p.read_bytes()).decode()}'>"
        for title, p in pngs
    )
    return (
        "<!doctype html>\n<html><head><meta charset='utf-8'><title>commserver trace report"
        f"</title></head>\n<body><h1>commserver trace report</h1>\n<p>{summary}</p>\n"
        f"{images}\n</body></html>\n"
    )
