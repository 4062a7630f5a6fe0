"""Shared fixtures: the FMUs are built once per session (stale ones only)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmus.build import DEFAULT_OUT, build_all


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    build_all(DEFAULT_OUT)
    return DEFAULT_OUT


@pytest.fixture(scope="session")
def portable_fmu_dir() -> Path:
    """The portable FMUs (``build --portable``), built once: stale ones only, from the
    runtime archive cached under build/portable."""
    from fmus import DEFAULT_PORTABLE_OUT

    build_all(DEFAULT_PORTABLE_OUT, portable=True)
    return DEFAULT_PORTABLE_OUT
