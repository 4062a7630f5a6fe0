"""Figures of the scenarios (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..engine.results import Result  # noqa: E402


def plot_signals(runs: Sequence[tuple[str, Result]], signals: Sequence[tuple[str, str]],
                 path: Path, title: str, styles: dict[str, dict] | None = None) -> Path:
    """One subplot per (column, y label), one line per (label, result); saved as PNG."""
    fig, axes = plt.subplots(len(signals), 1, figsize=(8, 2.3 * len(signals) + 0.6),
                             sharex=True, squeeze=False)
    for ax, (column, ylabel) in zip(axes[:, 0], signals):
        for label, res in runs:
            if column in res.names:
                ax.plot(res["time"], res[column], label=label,
                        **(styles or {}).get(label, {"lw": 1.2}))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
