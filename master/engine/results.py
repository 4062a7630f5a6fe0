"""Co-simulation results: a numpy structured array plus metadata, CSV and JSON files.

Files are written atomically (temporary file, then rename), so a crash or Ctrl-C never
leaves a half-written CSV. The metadata (``<name>.json`` beside the CSV) says whether the
run is complete and, if not, why it stopped.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Result:
    """``data``: structured array with field ``time`` then ``instance.variable`` fields."""

    data: np.ndarray
    metadata: dict

    @classmethod
    def from_table(cls, names: list[str], table: np.ndarray, metadata: dict) -> Result:
        dtype = [("time", "f8")] + [(n, "f8") for n in names]
        data = np.zeros(table.shape[0], dtype=dtype)
        for i, (field, _) in enumerate(dtype):
            data[field] = table[:, i]
        return cls(data=data, metadata=dict(metadata))

    @property
    def complete(self) -> bool:
        return bool(self.metadata.get("complete"))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def names(self) -> tuple[str, ...]:
        return self.data.dtype.names


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def to_csv_text(result: Result) -> str:
    names = result.names
    cols = np.column_stack([result.data[n] for n in names]) if len(result.data) else None
    lines = [",".join(names)]
    if cols is not None:
        lines += [",".join(repr(float(x)) for x in row) for row in cols]
    return "\n".join(lines) + "\n"


def write(result: Result, csv_path: Path) -> Path:
    """Write ``result`` as CSV and its metadata as JSON beside it; return the CSV path."""
    csv_path = Path(csv_path)
    atomic_write(csv_path, to_csv_text(result))
    atomic_write(csv_path.with_suffix(".json"),
                 json.dumps(result.metadata, indent=2, sort_keys=True, default=str) + "\n")
    return csv_path


def read_csv(csv_path: Path) -> Result:
    """Read a CSV written by :func:`write` (and its metadata, if present)."""
    csv_path = Path(csv_path)
    with open(csv_path) as f:
        names = f.readline().strip().split(",")
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    meta_path = csv_path.with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    return Result.from_table(names[1:], table.reshape(-1, len(names)), meta)
