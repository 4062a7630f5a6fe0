"""What another machine needs to give the same results: a lock of every dependency, no path
of this machine in the repository, FMUs that depend on the Python and not on its name, and
every result saying which environment computed it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
import yaml
from packaging.markers import default_environment
from packaging.requirements import Requirement

from fmus import provenance
from tests.paths import ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _requirements() -> list[Requirement]:
    project = PYPROJECT["project"]
    reqs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    return [Requirement(r) for r in reqs]


def test_lock_pins_every_dependency_of_pyproject_within_its_range():
    pins = provenance.read_lock()
    problems = []
    for req in _requirements():
        name = provenance.canonical_name(req.name)
        if name not in pins:
            problems.append(f"{req} is not pinned in constraints.txt")
        elif not req.specifier.contains(pins[name], prereleases=True):
            problems.append(f"constraints.txt pins {name}=={pins[name]}, outside {req}")
    assert not problems, "\n".join(problems) + "\n(refresh: bash scripts/lock.sh)"


def test_lock_is_closed_under_the_requirements_of_what_it_pins():
    """Every requirement of every pinned package (as installed here) is pinned too, so
    pip resolves nothing on its own on another machine."""
    pins = provenance.read_lock()
    env = default_environment() | {"extra": ""}
    missing = []
    for name in pins:
        try:
            requires = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue  # an extra that is not installed here
        for text in requires:
            req = Requirement(text)
            if req.marker is not None and not req.marker.evaluate(env):
                continue
            if provenance.canonical_name(req.name) not in pins:
                missing.append(f"{name} needs {req}")
    assert not missing, "\n".join(missing)


def test_lock_parser_reads_pins_and_ignores_comments(tmp_path):
    f = tmp_path / "c.txt"
    f.write_text("# header\nFMPy==0.3.32\nnumpy == 2.4.6  # comment\n\nscipy>=1\n")
    assert provenance.read_lock(f) == {"fmpy": "0.3.32", "numpy": "2.4.6"}


# an absolute path of one machine's folders: checkouts, homes, tool folders, temporary
# folders (system paths such as /usr/bin/python3.11 are fine)
MACHINE_PATH = re.compile(r"(?<![\w./~-])/(?:work|root|home|Users|tmp|mnt|opt|srv)(?=/|\b)"
                          r"|\.pyenv/")


def test_no_path_of_a_machine_in_the_repository():
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                           check=True).stdout.decode().split("\0")
    hits = []
    for name in filter(None, files):
        if name == "tests/project/test_reproducibility.py":
            continue  # the pattern and its examples (tested below)
        path = ROOT / name
        if not path.is_file() or path.suffix in (".png", ".fmu", ".ssp", ".parquet"):
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if MACHINE_PATH.search(line):
                hits.append(f"{name}:{n}: {line.strip()[:120]}")
    assert not hits, "machine paths:\n" + "\n".join(hits)


def test_machine_path_pattern_finds_what_it_must():
    for bad in ("SHARED = Path('/work/shared/tools')", "HOME=/root", "see /home/ann/x",
                "--before /tmp/speed", "~/.pyenv/versions/3.11.7/bin/python"):
        assert MACHINE_PATH.search(bad), bad
    for fine in ("/usr/bin/python3.11", "../../../tmp/evil", "results/tmp/x", "docs/work/y",
                 "tmp_path / 'x'", "/etc/os-release"):
        assert not MACHINE_PATH.search(fine), fine


def test_build_digest_does_not_depend_on_how_python_was_called():
    """`semiactive-ftc` (a console script: .venv/bin/python) and `.venv/bin/python3` must
    not rebuild each other's FMUs."""
    code = ("from fmus.build import SPECS, digest, interpreter; "
            "print(interpreter(), digest(SPECS[0]))")
    bin_dir = Path(sys.executable).parent
    seen = set()
    for name in ("python", "python3", f"python3.{sys.version_info.minor}"):
        exe = bin_dir / name
        if exe.exists():
            out = subprocess.run([str(exe), "-c", code], capture_output=True, text=True,
                                 check=True, cwd=ROOT).stdout
            seen.add(out)
    assert len(seen) == 1, seen


def test_version_names_the_release_python_and_lock():
    r = subprocess.run([sys.executable, "-m", "master", "--version"], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip()
    assert line.startswith(f"semiactive-ftc {provenance.package_version()} (Python 3.")
    assert "constraints.txt" in line or "the lock's versions" in line


@pytest.mark.slow
def test_run_metadata_records_the_environment(tmp_path, fmu_dir):
    out = tmp_path / "p"
    r = subprocess.run([sys.executable, "-m", "master", "run", "passive", "--out", str(out),
                        "--fmus", str(fmu_dir), "--stop", "0.2", "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "passive" and set(doc["runs"]) == {"passive_cmin",
                                                                   "passive_cmin_healthy"}
    run = json.loads((out / "passive_cmin.json").read_text())
    for env in (doc["environment"], run["environment"]):
        assert env == provenance.environment().as_dict()
        assert env["packages"]["fmpy"] == metadata.version("fmpy")


def test_changelog_and_citation():
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert changelog.startswith("# Changelog") and "## Unreleased" in changelog
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"].startswith("1.2")
    assert cff["version"] == PYPROJECT["project"]["version"]
    assert cff["type"] == "software" and cff["license"] == "MIT"
    paper = cff["references"][0]
    assert paper["doi"] == "10.1016/j.ifacol.2015.09.502"
    assert [a["family-names"] for a in paper["authors"]] == ["Nguyen", "Sename", "Dugard"]
