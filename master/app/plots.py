"""Figures of the scenarios (matplotlib, Agg backend: no display needed).

Units in axis labels are written one way everywhere: ``name (unit)`` with SI symbols,
``(1)`` for a dimensionless quantity. Every PNG is written atomically (:func:`save`): a
temporary file in the same folder, then a rename, so an interrupted run never leaves a
truncated figure and a symlink at the target is replaced, never written through.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..engine.results import FILE_MODE, Result  # noqa: E402


def describe(fig) -> dict[str, str]:
    """PNG text of a figure: ``Title`` its suptitle, ``Description`` the panels' titles and
    the legends' entries, one per line (what a reader or a test can check without
    looking at the pixels)."""
    parts = [ax.get_title() for ax in fig.axes if ax.get_title()]
    for legend in [*fig.legends, *(ax.get_legend() for ax in fig.axes)]:
        if legend is not None:
            parts += [t.get_text() for t in legend.get_texts()]
    title = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    return {"Title": title, "Description": "\n".join(dict.fromkeys(parts))}


def save(fig, path: Path, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG at ``path`` atomically (mode: the usual one of a new file), its
    titles and legends in the PNG's text (:func:`describe`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, dpi=dpi, format="png", metadata=describe(fig))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


def legend_below(fig, axes, ncol: int | None = None) -> None:
    """One legend for the figure, under the axes, so that it covers no curve."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        ncol = ncol or min(len(labels), 3)
        rows = -(-len(labels) // ncol)
        # room for the legend in inches (about 0.2 in per row of small text), whatever the
        # figure's height; the legend hangs from the axes' lower edge, not the figure's
        bottom = (0.15 + 0.2 * rows) / fig.get_figheight()
        fig.tight_layout(rect=(0, bottom, 1, 1))
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, bottom),
                   fontsize="small", frameon=False, ncol=ncol)
    else:
        fig.tight_layout()


def plot_signals(runs: Sequence[tuple[str, Result]], signals: Sequence[tuple[str, str]],
                 path: Path, title: str, styles: dict[str, dict] | None = None) -> Path:
    """One subplot per (column, y label), one line per (label, result); saved as PNG."""
    fig, axes = plt.subplots(len(signals), 1, figsize=(8, 2.3 * len(signals) + 1.0),
                             sharex=True, squeeze=False)
    for ax, (column, ylabel) in zip(axes[:, 0], signals):
        for label, res in runs:
            if column in res.names:
                ax.plot(res["time"], res[column], label=label,
                        **(styles or {}).get(label, {"lw": 1.2}))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    legend_below(fig, axes[:, 0])
    return save(fig, path)
