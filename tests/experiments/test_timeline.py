"""The timeline: occurrences in (tick, file order), repeats, jumps, and its place in a tick."""

from __future__ import annotations

from commserver.experiments.batch import BatchRun
from commserver.experiments.scenario import Entry, loads
from commserver.experiments.timeline import Timeline


def entry(index: int, tick: int, every: int | None = None, until: int | None = None) -> Entry:
    return Entry(index, tick, "stats", {}, every, until)


def fired(timeline: Timeline, ticks: range) -> list[tuple[int, int]]:
    return [(o.tick, o.entry.index) for t in ticks for o in timeline.due(t)]


def test_occurrences_run_by_tick_then_file_order_with_repeats_up_to_until() -> None:
    timeline = Timeline([entry(0, 3), entry(1, 2, every=2, until=6), entry(2, 2)])
    assert fired(timeline, range(1, 10)) == [(2, 1), (2, 2), (3, 0), (4, 1), (6, 1)]
    assert timeline.next_pending() is None


def test_a_clock_jump_runs_each_skipped_occurrence_in_order() -> None:
    timeline = Timeline([entry(0, 1, every=3), entry(1, 5)])
    assert [(o.tick, o.entry.index) for o in timeline.due(8)] == [(1, 0), (4, 0), (5, 1), (7, 0)]
    pending = timeline.next_pending()
    assert pending is not None
    assert pending.tick == 10


def test_entries_at_or_before_the_start_tick_are_not_rescheduled() -> None:
    timeline = Timeline([entry(0, 0), entry(1, 0, every=5)], after=0)
    assert fired(timeline, range(1, 11)) == [(5, 1), (10, 1)]


PAIR = """
[system]
delay = 1
[robots.a]
[robots.b]
[motion]
model = "static"
[[traffic]]
pattern = "p2p"
senders = ["a"]
to = "b"
every = 1
size = 4
"""


def deliveries_at(text: str, tick: int) -> int:
    run = BatchRun(loads(text), ticks=tick)
    for t in range(1, tick):
        run.step(t)
    before = run.core.stats.delivered
    run.step(tick)
    return run.core.stats.delivered - before


def test_an_entry_runs_before_the_copies_due_at_its_tick_are_handed_out() -> None:
    # a sends to b every tick with delay 1, so one copy is due at each tick from 2.
    cut = PAIR + '[[at]]\ntick = 3\nop = "shutdown_receive_link"\nargs = { name = "b" }\n'
    assert deliveries_at(PAIR, 3) == 1
    assert deliveries_at(cut, 3) == 0  # the link went down first: nothing reaches b at 3


def test_an_entry_changes_what_is_sent_during_its_own_tick() -> None:
    faster = PAIR + '[[at]]\ntick = 3\nop = "set_delay"\nargs = { delay = 0 }\n'
    # at 3: the copy sent at 2 (delay 1) and the one sent at 3 (now delay 0)
    assert deliveries_at(faster, 3) == 2
