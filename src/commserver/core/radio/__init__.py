"""The radio channel, one module per stage (radio v2; every model off by default).

Per copy, in this order (``pipeline.py``): links and capabilities (the thesis) ->
``obstruction`` (blocked) -> range (the thesis's sum rule) -> ``ramp`` -> ``pathloss``
+ ``reception`` -> the thesis's probability -> ``burst`` -> queue bound ->
``duplicate`` -> ``delay`` (base + propagation + jitter / reorder).

Each stage module declares its parameters (``PARAMS``) and any rules across them
(``RULES``) as ``core/params.py`` describes; ``RADIO_STAGES`` lists the per-copy ones,
and this package's ``PARAMS``/``TABLE``/``MODELS``/``RULES`` are built from it.
"""

from __future__ import annotations

from types import ModuleType

from commserver.core.params import Param, Rule
from commserver.core.radio import burst, delay, duplicate, pathloss, ramp, reception

RADIO_STAGES: tuple[ModuleType, ...] = (ramp, pathloss, reception, burst, duplicate, delay)


def params_of(stages: tuple[ModuleType, ...]) -> tuple[Param, ...]:
    """Every parameter the stages declare, in stage order."""
    return tuple(p for stage in stages for p in stage.PARAMS)


def rules_of(stages: tuple[ModuleType, ...]) -> tuple[Rule, ...]:
    """Every rule the stages declare (a stage without ``RULES`` has none)."""
    return tuple(r for stage in stages for r in getattr(stage, "RULES", ()))


def models_of(params: tuple[Param, ...]) -> dict[str, tuple[Param, ...]]:
    """model -> its parameters, in declaration order."""
    models: dict[str, tuple[Param, ...]] = {}
    for param in params:
        models[param.model] = (*models.get(param.model, ()), param)
    return models


PARAMS: tuple[Param, ...] = params_of(RADIO_STAGES)
RULES: tuple[Rule, ...] = rules_of(RADIO_STAGES)
TABLE: dict[str, Param] = {p.key: p for p in PARAMS}
MODELS: dict[str, tuple[Param, ...]] = models_of(PARAMS)
ROLE_MODELS = tuple(m for m, params in MODELS.items() if any(p.role for p in params))

__all__ = ["MODELS", "PARAMS", "RADIO_STAGES", "ROLE_MODELS", "RULES", "TABLE"]
