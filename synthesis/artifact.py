"""Write/read the synthesis artifact (JSON, schema_version 1), deterministically.

:func:`read` gives the document (what the certificate judges); :func:`load` its typed
views, the designs the FMUs and the reference loop run (:class:`fmus.core.design.Design`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fmus.core.design import Design

SCHEMA_VERSION = 1
DEFAULT_PATH = Path(__file__).with_name("artifact.json")
DIGITS = 10


def _clean(v):
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            return None
        r = float(f"{f:.{DIGITS}g}")
        return 0.0 if r == 0.0 else r
    return v


def dumps(artifact: dict) -> str:
    return json.dumps(_clean(artifact), sort_keys=True, indent=1) + "\n"


def write(artifact: dict, path: Path = DEFAULT_PATH) -> Path:
    path = Path(path)
    path.write_text(dumps(artifact))
    return path


def read(path: Path = DEFAULT_PATH) -> dict:
    d = json.loads(Path(path).read_text())
    if d.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"{path}: schema_version {d.get('schema_version')!r}, expected "
                         f"{SCHEMA_VERSION}")
    return d


def load(path: Path = DEFAULT_PATH) -> Design:
    """The artifact's designs: model parameters, controller and estimator."""
    return Design.from_dict(read(path))
