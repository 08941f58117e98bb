"""The radio channel, one module per stage (radio v2; every model off by default).

Per copy, in this order (``pipeline.py``): links and capabilities (the thesis) ->
``obstruction`` (blocked) -> range (the thesis's sum rule) -> ``ramp`` -> ``pathloss``
+ ``reception`` -> the thesis's probability -> ``burst`` -> queue bound ->
``duplicate`` -> ``delay`` (base + propagation + jitter / reorder).
"""

from __future__ import annotations

from commserver.core.params import Param
from commserver.core.radio import burst, delay, duplicate, pathloss, ramp, reception

PARAMS: tuple[Param, ...] = (
    *ramp.PARAMS,
    *pathloss.PARAMS,
    *reception.PARAMS,
    *burst.PARAMS,
    *duplicate.PARAMS,
    *delay.PARAMS,
)
TABLE: dict[str, Param] = {p.key: p for p in PARAMS}
MODELS: dict[str, tuple[Param, ...]] = {}
for _param in PARAMS:
    MODELS.setdefault(_param.model, ())
    MODELS[_param.model] += (_param,)
ROLE_MODELS = tuple(m for m, params in MODELS.items() if any(p.role for p in params))

__all__ = ["MODELS", "PARAMS", "ROLE_MODELS", "TABLE"]
