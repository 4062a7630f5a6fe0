"""Bode plots of the closed loop at both vertices vs passive dampers (matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .verify import freq_response  # noqa: E402


def plot(curves: dict, path: Path) -> Path:
    """curves: label -> (A, B, C) from zr [m] to (zs_ddot, zus, zdef)."""
    f = np.logspace(-1, np.log10(30.0), 400)
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True)
    names = ("zr -> zs_ddot [1/s^2]", "zr -> zus [-]", "zr -> zdef [-]")
    for label, (A, B, C) in curves.items():
        G = np.abs(freq_response(A, B, C, 2 * np.pi * f)[:, :, 0])
        for i, ax in enumerate(axes):
            ax.loglog(f, G[:, i], label=label)
    for ax, n in zip(axes, names):
        ax.set_ylabel(n)
        ax.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("frequency [Hz]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
