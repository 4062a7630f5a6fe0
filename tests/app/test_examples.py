"""examples/ run as a user runs them: from another folder, headless, with the venv's Python."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from tests.paths import ROOT

EXAMPLES = ROOT / "examples"


def _headless_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.mark.slow
def test_bump_python_api_example_runs_and_plots(tmp_path, fmu_dir):
    r = subprocess.run([sys.executable, str(EXAMPLES / "bump_python_api.py")], cwd=tmp_path,
                       env=_headless_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    png = tmp_path / "results" / "examples" / "bump_api.png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # nothing else added
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    peaks = dict(re.findall(r"^(LPV nominal|LPV-FTC): peak \|zs\| = ([0-9.]+) m", r.stdout,
                            re.M))
    assert set(peaks) == {"LPV nominal", "LPV-FTC"}, r.stdout
    # The paper's point (Fig. 6), as in the README's bump table: FTC lowers the peak.
    assert float(peaks["LPV-FTC"]) < float(peaks["LPV nominal"])
    alphas = [float(a) for a in re.findall(r"alpha_hat\(6 s\) = ([0-9.]+)", r.stdout)]
    assert len(alphas) == 2 and all(abs(a - 0.5) < 0.05 for a in alphas)


@pytest.mark.slow
def test_example_takes_the_fmu_folder_and_output_name(tmp_path, fmu_dir):
    out = tmp_path / "figs" / "mine.png"
    out.parent.mkdir()
    r = subprocess.run([sys.executable, str(EXAMPLES / "bump_python_api.py"), "--fmus",
                        str(fmu_dir), "--out", str(out)], cwd=tmp_path, env=_headless_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert out.is_file() and not (tmp_path / "results").exists()


def test_examples_are_ruff_clean():
    r = subprocess.run([sys.executable, "-m", "ruff", "check", str(EXAMPLES)], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
