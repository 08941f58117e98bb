"""Where the architecture page puts the facade; it lives in ``system.py`` (its v1 home,
which other branches edit) until those edits have landed, and is the same class."""

from commserver.core.system import CommSystem

__all__ = ["CommSystem"]
