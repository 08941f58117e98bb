"""What scripts/plot_radio.py and scripts/plot_medium.py share: matplotlib on the Agg
backend (no display needed), imported only when a figure is drawn so the scripts'
measuring functions load without it, and saving a finished figure as a PNG.

The plot scripts import it as a sibling module: ``python scripts/plot_*.py`` puts
scripts/ first on the import path.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Figure, out: Path) -> None:
    """Lay the figure out, write it to ``out`` (its folder made if missing), free it."""
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    pyplot().close(fig)
