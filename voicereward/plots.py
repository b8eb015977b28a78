"""Figures as every module of the project draws them: matplotlib's file-only backend (no
screen needed: tests, CI and servers have none), written to PNG and freed."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """``matplotlib.pyplot.subplots`` on the Agg backend (imported only when plotting)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def save(figure: Any, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Lay out ``figure``, write it as a PNG (creating its folder) and close it."""
    import matplotlib.pyplot as plt

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(out, dpi=dpi)
    plt.close(figure)
    return out
