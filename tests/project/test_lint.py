"""The code base stays ruff clean (configuration in pyproject.toml)."""

import subprocess
import sys

from tests.paths import ROOT


def test_ruff_clean():
    paths = [p for p in ("fmus", "master", "synthesis", "tests", "benchmarks")
             if (ROOT / p).exists()]
    r = subprocess.run([sys.executable, "-m", "ruff", "check", *paths], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
