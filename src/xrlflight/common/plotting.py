"""The one plotting setup: matplotlib without a screen, the colours, atomic figure files.

Figures are always drawn from run files and results, never from typed-in numbers.
"""

from __future__ import annotations

from pathlib import Path

from xrlflight.common.files import atomic_path

# The Okabe-Ito palette (colour-blind safe): environments give their reward types these colours.
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00")
TOTAL_COLOUR = "#000000"


def pyplot():
    """matplotlib.pyplot on the Agg backend (no screen needed), imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path) -> Path:
    """Write a figure atomically (format from the file name's suffix) and close it."""
    plt = pyplot()
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path
