"""Bode plots of the closed loop at both vertices vs passive dampers (matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .verify import freq_response  # noqa: E402

_STYLE = {"LPV rho_min": {"color": "tab:red", "lw": 2.6, "alpha": 0.55},
          "LPV rho_max": {"color": "darkred", "lw": 1.2, "ls": "--"},
          "passive c_min": {"color": "0.65", "lw": 1.0, "ls": ":"},
          "passive c0": {"color": "0.35", "lw": 1.2},
          "passive c_max": {"color": "0.1", "lw": 1.0, "ls": "-."}}


def plot(curves: dict, path: Path) -> Path:
    """curves: label -> (A, B, C, D) from zr [m] to (zs_ddot, zus, zdef).

    The LPV curves are the linear closed loop of the design (no semi-active saturation)
    at the two vertices; where they coincide, the wide pale line is rho_min and the dashed
    one on it rho_max."""
    f = np.logspace(-1, np.log10(30.0), 400)
    fig, axes = plt.subplots(3, 1, figsize=(7, 9.5), sharex=True)
    names = ("|zr -> zs_ddot| (1/s²)", "|zr -> zus| (1)", "|zr -> zdef| (1)")
    for label, (A, B, C, D) in curves.items():
        G = np.abs(freq_response(A, B, C, 2 * np.pi * f, D)[:, :, 0])
        for i, ax in enumerate(axes):
            ax.loglog(f, G[:, i], label=label, **_STYLE.get(label, {}))
    for ax, n in zip(axes, names):
        ax.set_ylabel(n)
        ax.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("frequency (Hz)")
    fig.suptitle("Road height to body acceleration, wheel travel and suspension deflection:\n"
                 "the LPV/H-inf design at its two vertices (linear, unsaturated) against "
                 "passive dampers", fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_level_scan(scan: list[dict], chosen_cap: float, passive_level: float,
                    path: Path) -> Path:
    """The achievable (rho_max, rho_min) performance-level pairs with a common P."""
    g_max = [s["gamma_rho_max"] for s in scan]
    g_min = [s["gamma_rho_min"] for s in scan]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(g_max, g_min, "o-", label="minimal rho_min level for a rho_max cap")
    for s in scan:
        ax.annotate(f"{s['cap_factor']:g}x", (s["gamma_rho_max"], s["gamma_rho_min"]),
                    textcoords="offset points", xytext=(4, 4), fontsize=8)
    chosen = [s for s in scan if s["cap_factor"] == chosen_cap]
    if chosen:
        ax.plot(chosen[0]["gamma_rho_max"], chosen[0]["gamma_rho_min"], "r*", ms=14,
                label=f"chosen ({chosen_cap:g}x passive)")
    ax.axvline(passive_level, color="0.5", ls="--", lw=1, label="passive c0 level")
    ax.axhline(passive_level, color="0.5", ls="--", lw=1)
    ax.set_xlabel("H-inf level at rho_max")
    ax.set_ylabel("H-inf level at rho_min")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Per-vertex levels with a common P")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
