"""Heatmap figures of a sweep (matplotlib, Agg backend)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..app.plots import plt
from ..engine import results as results_io
from .spec import Spec


def _matrix(grid) -> np.ndarray:
    m = np.full((len(grid.ys), len(grid.xs)), np.nan)
    for i, y in enumerate(grid.ys):
        for j, x in enumerate(grid.xs):
            v = grid.mean(x, y)
            if v is not None:
                m[i, j] = v
    return m


def _panel(ax, title: str, grid, spec: Spec, relative: bool) -> None:
    m = _matrix(grid)
    if relative:  # symmetric about 0, green where FTC is better
        lim = np.nanmax(np.abs(m)) if np.isfinite(m).any() else 1.0
        lim = lim if lim > 0 else 1.0
        im = ax.imshow(m, cmap="RdYlGn_r", vmin=-lim, vmax=lim, aspect="auto")
    else:
        im = ax.imshow(m, cmap="viridis", aspect="auto")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if math.isfinite(m[i, j]):
                r, g, b, _ = im.cmap(im.norm(m[i, j]))
                dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
                ax.text(j, i, f"{m[i, j]:+.1f}" if relative else f"{m[i, j]:.3g}",
                        ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    ax.set_xticks(range(len(grid.xs)), [str(v) for v in grid.xs], fontsize=7)
    ax.set_yticks(range(len(grid.ys)), [str(v) for v in grid.ys], fontsize=7)
    ax.set_xlabel(str(spec.report.x), fontsize=8)
    ax.set_ylabel(str(spec.report.y), fontsize=8)
    ax.set_title(title, fontsize=8)
    ax.figure.colorbar(im, ax=ax, shrink=0.8)


def _save(fig, path: Path, title: str) -> Path:
    """The figure as a PNG at ``path`` (whose folder exists), written atomically: a
    symlink planted at the file is replaced, never written through."""
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    plt.close(fig)
    results_io.atomic_write(path, buf.getvalue())
    return path


def draw(panels: list[tuple[str, object, bool]], spec: Spec, path: Path, title: str) -> Path:
    """One group's panels (title, grid, relative) on a grid of subplots."""
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for ax, (t, grid, relative) in zip(axes.flat, panels):
        _panel(ax, t, grid, spec, relative)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    return _save(fig, path, title)


def overview(items: list[tuple[str, tuple]], spec: Spec, path: Path, title: str) -> Path:
    """The first panel of every group side by side (the summary figure)."""
    cols = min(4, len(items))
    rows = math.ceil(len(items) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, (label, (_, grid, relative)) in zip(axes.flat, items):
        _panel(ax, label, grid, spec, relative)
    for ax in list(axes.flat)[len(items):]:
        ax.axis("off")
    return _save(fig, path, title)
