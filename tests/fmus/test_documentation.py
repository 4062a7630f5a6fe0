"""Each FMU carries its own documentation (FMI 2.0 section 2.3): documentation/index.html,
documentation/externalDependencies.txt and the model.png icon, from its declarations."""

from __future__ import annotations

import importlib
import struct
import zipfile
from html.parser import HTMLParser

import pytest
from fmpy import read_model_description

from fmus import documentation
from fmus.build import SPECS, build_one
from fmus.slaves.quarter_car import QuarterCarSlave

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Tables(HTMLParser):
    """The rows of every <table>, as lists of cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("model", [s.model for s in SPECS])
def test_fmu_carries_documentation_and_icon(fmu_dir, model):
    path = fmu_dir / f"{model}.fmu"
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert {"model.png", "documentation/index.html",
                "documentation/externalDependencies.txt"} <= names
        page = z.read("documentation/index.html").decode("utf-8")
        icon = z.read("model.png")
        deps = z.read("documentation/externalDependencies.txt").decode("utf-8")
    assert _png_size(icon) == (128, 128)
    assert "numpy" in deps and "libpython" in deps
    md = read_model_description(str(path))
    parser = _Tables()
    parser.feed(page)
    variables = next(t for t in parser.tables if t and t[0][:2] == ["Variable", "Causality"])
    head, body = variables[0], variables[1:]
    col = {h: k for k, h in enumerate(head)}
    assert [r[col["Variable"]] for r in body] == [v.name for v in md.modelVariables]
    for row, v in zip(body, md.modelVariables):
        assert row[col["Causality"]] == v.causality
        assert row[col["Variability"]] == v.variability
        assert row[col["Unit"]] == (v.unit or "")
        assert row[col["Description"]] == v.description
        for bound in ("min", "max"):
            value = getattr(v, bound)
            cell = row[col[bound.capitalize()]]
            assert (cell == "") == (value is None), (v.name, bound)
            if value is not None:
                assert float(cell) == pytest.approx(float(value), rel=1e-5)
    assert md.guid in page and "10.1016/j.ifacol.2015.09.502" in page
    assert documentation.valid_step_text(_impl(model)) in page
    for ref, _ in documentation.MODELS[model].equations:
        assert ref in page


def _impl(model: str):
    spec = next(s for s in SPECS if s.model == model)
    return getattr(importlib.import_module(f"fmus.slaves.{spec.module}"), spec.cls)


def test_validated_step_range_is_printed_when_declared():
    class Declared(QuarterCarSlave):
        VALID_STEP = (1e-4, 2e-3)

    starts = documentation.start_values(QuarterCarSlave)
    page = documentation.index_html("QuarterCar", Declared, starts)
    assert "Validated for communication steps from 0.0001 s to 0.002 s." in page
    bare = documentation.index_html("QuarterCar", QuarterCarSlave, starts)
    if getattr(QuarterCarSlave, "VALID_STEP", None) is None:
        assert "declares no validated communication-step range" in bare


def test_icons_are_deterministic_and_distinct():
    a = documentation.icon_png("QuarterCar")
    assert a == documentation.icon_png("QuarterCar")
    assert a != documentation.icon_png("RoadProfile")


def test_an_undescribed_fmu_is_a_clear_error():
    with pytest.raises(KeyError, match="no entry in fmus.documentation.MODELS"):
        documentation.index_html("NoSuchModel", QuarterCarSlave, {})


@pytest.mark.parametrize("model", ["QuarterCar", "FafeEstimator"])
def test_build_is_byte_reproducible(tmp_path, model):
    spec = next(s for s in SPECS if s.model == model)
    a, _ = build_one(spec, tmp_path / "a", force=True)
    b, _ = build_one(spec, tmp_path / "b", force=True)
    assert a.read_bytes() == b.read_bytes()
