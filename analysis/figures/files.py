"""Writing a figure: one PNG and one PDF beside each other."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, path: str | Path, dpi: int = 130) -> list[Path]:
    """Write ``fig`` as ``path``.png and ``path``.pdf, cropped to what is drawn, and close it;
    returns the two files. A ``.png`` or ``.pdf`` ending of ``path`` is dropped; any other
    dot stays in the name (``sliding-m10-V0.1``)."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".png", ".pdf") else path
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = [stem.parent / f"{stem.name}{ending}" for ending in (".png", ".pdf")]
    for target in out:
        fig.savefig(target, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out
