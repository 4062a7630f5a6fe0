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
from pathlib import Path
from types import ModuleType

SOURCE = Path(__file__).resolve().parent / "_kernels.c"  # absent inside an FMU

KERNELS: ModuleType | None = None
REASON = ""
if os.environ.get("SFTC_PURE_PYTHON", "") not in ("", "0"):
    REASON = "SFTC_PURE_PYTHON is set"
else:
    try:
        KERNELS = importlib.import_module("._kernels", __package__)
    except ImportError as e:  # not compiled (a source tree without `pip install -e .`)
        REASON = f"{type(e).__name__}: {e}"
    if KERNELS is not None and SOURCE.is_file():  # a source tree, not an FMU
        # imported here only: inside an FMU whose instantiation fails, OpenSSL's _hashlib
        # turns pythonfmu 0.7.0's double free at exit into heap corruption
        import hashlib

        compiled = getattr(KERNELS, "SOURCE_SHA256", "")
        if compiled != hashlib.sha256(SOURCE.read_bytes()).hexdigest():
            # a checkout updated since `pip install -e .`: the module's state layouts and
            # operations may differ from the Python code beside it
            KERNELS, REASON = None, (f"{KERNELS.__file__} was compiled from another "
                                     f"{SOURCE.name} (rebuild it: pip install -e .)")
