"""Matplotlib figures saved atomically; the headless Agg backend is chosen here, once."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: every figure is written to a file, never shown
import matplotlib.pyplot as plt  # noqa: E402

from rlctl.output.atomic import atomic_path  # noqa: E402

__all__ = ["plt", "save_figure"]


def save_figure(fig, path: Path, dpi: int = 100) -> None:
    """Write ``fig`` as a PNG at ``path`` atomically, then free it."""
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
