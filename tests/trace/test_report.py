"""The report's model curve is the configured model's own, and absent without one."""

from __future__ import annotations

from commserver.trace.recorder import TracedCore, header, records_of
from commserver.trace.report import model_curve


def test_the_curve_follows_the_configured_ramp_and_is_absent_without_a_model() -> None:
    core = TracedCore()
    first = header(core, {}, False, {})
    assert model_curve(records_of(core, first), [5.0]) is None  # no loss model on
    core = TracedCore()
    core.run_op("set_ramp", {"params": {"full_range": 10, "zero_range": 30}})
    curve = model_curve(records_of(core, first), [5.0, 20.0, 40.0])
    assert curve is not None
    full, middle, none = curve
    assert (full, none) == (1.0, 0.0)
    # the ramp delivers half at its midpoint; 200 probes, 4 standard errors = 0.14
    assert abs(middle - 0.5) <= 0.15
