"""Matplotlib figures saved as ``reports/<chapter>/figures/<name>.png``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def _show_in_notebook(path: Path) -> None:
    # The Agg backend draws nothing into a notebook; a kernel shows the saved PNG instead, so the
    # executed notebook and its HTML page hold every figure.
    try:
        from IPython import get_ipython
    except ImportError:
        return
    shell = get_ipython()
    if shell is not None and hasattr(shell, "kernel"):
        from IPython.display import Image, display

        display(Image(filename=str(path)))


def save_figure(fig: Figure, output_dir: str | Path, name: str, *, dpi: int = 120) -> Path:
    """Save ``fig`` as ``<output_dir>/figures/<name>.png`` (named after the dissertation's figure), show it in a notebook, close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        the figure.
    output_dir : str or Path
        the chapter's output folder.
    name : str
        the file stem.
    dpi : int, optional
        resolution of the PNG.

    Returns
    -------
    Path
        the PNG; inside a Jupyter kernel it is also displayed as the cell's output.
    """
    path = Path(output_dir) / "figures" / f"{name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    _show_in_notebook(path)
    return path
