"""The compiled per-step kernels of the FMU cores (fmus/core/_kernels.c); everything else
is in pyproject.toml. ``pip install -e .`` builds the extension in place. It is optional:
without a C compiler the install still succeeds and the cores run their Python reference
code (fmus/core/native.py says why); building the FMUs then stops with a message naming
the missing compiler or headers."""

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "fmus.core._kernels", ["fmus/core/_kernels.c"], optional=True,
    # IEEE double arithmetic in the written order (no fused multiply-add): the kernels
    # reproduce the Python cores' operations (tests/cores/test_kernels.py).
    extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Wextra"])])
