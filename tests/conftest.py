"""Shared fixtures: the FMUs are built once per session (stale ones only)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmus.build import DEFAULT_OUT, build_all


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    build_all(DEFAULT_OUT)
    return DEFAULT_OUT
