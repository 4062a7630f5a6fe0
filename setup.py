"""The compiled per-step kernels of the FMU cores (fmus/core/_kernels.c); everything else
is in pyproject.toml. ``pip install -e .`` builds the extension in place. It is optional:
without a C compiler the install still succeeds and the cores run their Python reference
code (fmus/core/native.py says why); building the FMUs then stops with a message naming
the missing compiler or headers."""

import hashlib
from pathlib import Path

from setuptools import Extension, setup

SOURCE = "fmus/core/_kernels.c"
# the source's digest compiled in: fmus/core/native.py refuses a module built from another
SHA256 = hashlib.sha256((Path(__file__).resolve().parent / SOURCE).read_bytes()).hexdigest()

setup(ext_modules=[Extension(
    "fmus.core._kernels", [SOURCE], optional=True,
    define_macros=[("SFTC_KERNELS_SHA256", f'"{SHA256}"')],
    # IEEE double arithmetic in the written order (no fused multiply-add): the kernels
    # reproduce the Python cores' operations (tests/cores/test_kernels.py).
    extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Wextra"])])
