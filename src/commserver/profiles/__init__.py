"""Radio profiles shipped with commserver: ``--radio NAME`` loads ``NAME.toml`` from here
when no file of that name exists.  Each file says what it models and where its values
come from; docs/realism.md compares them with ns-3.
"""

from __future__ import annotations

from importlib import resources

SUFFIX = ".toml"


def names() -> list[str]:
    """The shipped profiles' names (``wifi-a-6mbps``, ...), sorted."""
    return sorted(
        entry.name.removesuffix(SUFFIX)
        for entry in resources.files(__name__).iterdir()
        if entry.name.endswith(SUFFIX)
    )


def text(name: str) -> str | None:
    """A shipped profile's TOML text, or None when there is no such profile."""
    if name not in names():
        return None
    return resources.files(__name__).joinpath(name + SUFFIX).read_text()
