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
def passive_ssp(tmp_path_factory, fmu_dir: Path) -> Path:
    """A good SSP archive (the passive c0 car on the bump) for tests to spoil."""
    from master.interop import ssp

    return ssp.export("passive_c0", "ftc", tmp_path_factory.mktemp("ssp") / "p.ssp", fmu_dir)


@pytest.fixture(scope="session")
def portable_fmu_dir() -> Path:
    """The portable FMUs (``build --portable``), built once: stale ones only, from the
    runtime archive cached under build/portable."""
    from fmus import DEFAULT_PORTABLE_OUT

    build_all(DEFAULT_PORTABLE_OUT, portable=True)
    return DEFAULT_PORTABLE_OUT
