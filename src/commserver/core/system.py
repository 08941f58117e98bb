"""The v1 home of CommSystem; the facade now lives in ``model.py``."""

from commserver.core.fanout import INDEX_THRESHOLD
from commserver.core.model import CommSystem

__all__ = ["INDEX_THRESHOLD", "CommSystem"]
