"""The compiled per-step kernels of the cores (``_kernels.c``), if they can be loaded.

``KERNELS`` is the extension module, or None (then ``REASON`` says why and every core runs
its Python reference code, same results within the tolerances of tests/cores/test_kernels.py).
``pip install -e .`` compiles it in place (setup.py); ``semiactive-ftc build`` compiles it
into every FMU beside the bundled cores. ``SFTC_PURE_PYTHON=1`` in the environment selects
the Python reference code (for comparisons and debugging). A core takes ``KERNELS`` when it
is constructed (its ``_k``); setting ``_k = None`` on one object selects its Python code.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

KERNELS: ModuleType | None = None
REASON = ""
if os.environ.get("SFTC_PURE_PYTHON", "") not in ("", "0"):
    REASON = "SFTC_PURE_PYTHON is set"
else:
    try:
        KERNELS = importlib.import_module("._kernels", __package__)
    except ImportError as e:  # not compiled (a source tree without `pip install -e .`)
        REASON = f"{type(e).__name__}: {e}"
