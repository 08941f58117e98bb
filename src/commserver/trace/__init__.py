"""The decision trace: record a run (``recorder``), replay it (``replay``), read it
(``analysis``, ``report``, ``export``, ``show``).  Sans I/O but for reading files; the
file writer of a running server is ``server/trace.py``.  Format: ``protocol/trace.md``."""
