"""docs/interfaces.md is what the generator writes now, and says what the code does."""

from __future__ import annotations

import difflib
import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmus import documentation
from fmus.build import SPECS
from master.app import interface_doc
from master.app.cli import main
from master.engine.system import Connection
from master.scenarios import SCENARIOS, describe
from tests.paths import ROOT

COMMITTED = ROOT / "docs" / "interfaces.md"


def _impl(spec):
    return getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)


@pytest.fixture(scope="module")
def generated() -> str:
    return interface_doc.generate()


def test_committed_interfaces_md_is_up_to_date(generated):
    committed = COMMITTED.read_text(encoding="utf-8")
    if committed != generated:
        diff = "".join(list(difflib.unified_diff(
            committed.splitlines(True), generated.splitlines(True), "docs/interfaces.md",
            "generated"))[:60])
        pytest.fail("docs/interfaces.md is stale: run `semiactive-ftc docs` and commit it\n"
                    + diff)


def test_docs_command_writes_the_generated_file(tmp_path, generated, capsys):
    assert main(["docs", "--out", str(tmp_path / "new")]) == 0
    out = tmp_path / "new" / "interfaces.md"
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_text(encoding="utf-8") == generated


def test_every_fmu_is_described():
    assert set(documentation.MODELS) == {s.model for s in SPECS}


def _section(text: str, title: str) -> str:
    start = text.index(f"\n### {title}\n")
    end = text.find("\n### ", start + 1)
    return text[start:end if end > 0 else None]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.model)
def test_each_fmu_section_lists_every_variable_with_unit_and_range(generated, spec):
    section = _section(generated, spec.model)
    rows = {line.split("|")[1].strip().strip("`"): [c.strip() for c in line.split("|")[1:-1]]
            for line in section.splitlines() if line.startswith("| `")}
    impl = _impl(spec)
    assert list(rows) == [v.name for v in impl.VARIABLES]
    for v in impl.VARIABLES:
        _, causality, typ, _, unit, rng, deps, _ = rows[v.name]
        assert (causality, typ, unit) == (v.causality, v.type, v.unit)
        assert deps == ", ".join(v.depends)
        if v.min is not None:
            assert rng.startswith(f"[{documentation.fmt_value(v.min)},")
        if v.max is not None:
            assert rng.endswith(f", {documentation.fmt_value(v.max)}]")


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.model)
def test_documented_start_values_are_those_of_the_built_fmu(fmu_dir, spec):
    """The start values the documents print come from instantiating the class, as the
    build does: they must be exactly the modelDescription.xml's."""
    starts = documentation.start_values(_impl(spec), spec.resources)
    md = read_model_description(str(fmu_dir / f"{spec.model}.fmu"))
    for v in md.modelVariables:
        if v.causality == "output":
            continue
        doc = starts[v.name]
        if v.type == "Real":
            assert float(doc) == pytest.approx(float(v.start), rel=1e-15), v.name
        elif v.type == "Boolean":
            assert bool(doc) == (str(v.start).lower() == "true"), v.name
        else:
            assert int(doc) == int(v.start), v.name


_ARROW = re.compile(r"^(\S+) \((\w+)\)\s+--\[ (.*?)\s*\]-->  (\S+) \((\w+)\)$")


def _edges(diagram: list[str]) -> set[tuple[str, str, str, str]]:
    """(source instance, output, destination instance, input) drawn by a diagram."""
    out = set()
    for line in diagram:
        m = _ARROW.match(line)
        assert m, line
        for token in m.group(3).split(", "):
            src, _, dst = token.partition(" -> ")
            src = src.rstrip("*")
            out.add((m.group(1), src, m.group(4), dst or src))
    return out


def test_every_connection_is_in_its_configuration_diagram():
    classes = {s.model: _impl(s) for s in SPECS}
    confs = describe.configurations(describe.scenario_runs())
    assert len(confs) >= 3
    for conf in confs:
        drawn = _edges(describe.flow_diagram(conf.system, classes))
        wanted = {(*Connection.split(c.src), *Connection.split(c.dst))
                  for c in conf.system.connections}
        assert drawn == wanted, conf.number


def test_feedthrough_outputs_are_starred():
    classes = {s.model: _impl(s) for s in SPECS}
    runs = describe.scenario_runs()
    passive = next(r.system for r in runs["bump"] if r.name == "passive_c0")
    diagram = "\n".join(describe.flow_diagram(passive, classes))
    assert "F_req*" in diagram  # the passive damper's F_req depends on zdef_dot directly
    assert "zdef_dot*" not in diagram
    system = next(r.system for r in runs["bump"] if r.name == "ftc")
    diagram = "\n".join(describe.flow_diagram(system, classes))
    assert "*" not in diagram  # the LPV controller holds its request: no feed-through


def test_every_scenario_and_run_is_documented(generated):
    for name, make in SCENARIOS.items():
        section = generated[generated.index(f"### `semiactive-ftc run {name}`"):]
        section = section[:section.find("\n### ", 1)] if "\n### " in section[1:] else section
        for run in make(Path("build/fmus")):
            assert f"| `{run.name}` | {run.label} |" in section, (name, run.name)


def test_unconnected_inputs_are_named():
    classes = {s.model: _impl(s) for s in SPECS}
    runs = describe.scenario_runs()
    conf = next(c for c in describe.configurations(runs)
                if any(r.name == "passive_cmin" for _, r in c.runs))
    text = "\n".join(describe._configuration_md(conf, classes))
    assert "`plant.F_req` = 0 N" in text  # the soft passive damper: no controller


_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


_DOCS = ["README.md", "CONTRIBUTING.md", "benchmarks/README.md",
         *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]


def _relative_targets(doc: str) -> list[str]:
    text = (ROOT / doc).read_text(encoding="utf-8")
    return [t for t in _LINK.findall(text) if "://" not in t and not t.startswith("mailto:")]


@pytest.mark.parametrize("doc", _DOCS)
def test_relative_links_and_figures_exist(doc):
    """Every image and relative link of a document names a file of the repository."""
    missing = [t for t in _relative_targets(doc) if not ((ROOT / doc).parent / t).exists()]
    assert not missing, missing


@pytest.mark.parametrize("doc", [d for d in _DOCS if d.startswith("docs/")])
def test_docs_pages_link_only_inside_the_site(doc):
    """The site holds docs/ alone: a page's relative link must stay inside it."""
    docs = (ROOT / "docs").resolve()
    outside = [t for t in _relative_targets(doc)
               if not ((ROOT / doc).parent / t).resolve().is_relative_to(docs)]
    assert not outside, outside


@pytest.mark.slow
def test_the_site_builds_strictly(tmp_path):
    """`mkdocs build --strict` over mkdocs.yml (the docs extra, which scripts/test.sh
    installs): every page in the nav, no broken link or anchor, no warning."""
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
                        "--config-file", str(ROOT / "mkdocs.yml"),
                        "--site-dir", str(tmp_path / "site")],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    for page in ["index.html", "results/index.html", "interfaces/index.html"]:
        assert (tmp_path / "site" / page).is_file(), page
    home = (tmp_path / "site" / "index.html").read_text(encoding="utf-8")
    assert "figures/fig6_zs.png" in home
