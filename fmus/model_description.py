"""Complete pythonfmu's modelDescription.xml from the FMU classes' declarations.

pythonfmu writes variables without units or ranges and a ModelStructure without
dependencies or InitialUnknowns: ``fmpy validate`` then fails and masters
such as OMSimulator see false algebraic loops. :func:`complete` adds, from the same
:class:`~fmus.slaves.variables.Var` tuple that registers the variables at run time:
UnitDefinitions, a unit/description/min/max on every variable, ModelStructure Outputs
with their true direct dependencies, InitialUnknowns and a DefaultExperiment.
"""

from __future__ import annotations

import uuid
import xml.etree.ElementTree as ET
from collections.abc import Iterable

from .slaves.variables import Var

# Unit name -> SI base-unit exponents (and factor) for <UnitDefinitions>.
UNITS: dict[str, dict[str, float]] = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "m2/s": {"m": 2, "s": -1},
    "m2/s5": {"m": 2, "s": -5},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "1/N": {"kg": -1, "m": -1, "s": 2},
    "1/N2": {"kg": -2, "m": -2, "s": 4},
    "1/m2": {"m": -2},
    "s4/m2": {"m": -2, "s": 4},
    "km/h": {"m": 1, "s": -1, "factor": 1.0 / 3.6},
}

# Order of the optional children of <fmiModelDescription> in the FMI 2.0 schema.
_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
          "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
          "ModelStructure")

DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "6", "stepSize": "0.001"}


def _fmt(x: float) -> str:
    return f"{x:.16g}"


def _unit_definitions(units: Iterable[str]) -> ET.Element:
    node = ET.Element("UnitDefinitions")
    for name in sorted(set(units)):
        if name not in UNITS:
            raise KeyError(f"unit {name!r} has no SI definition in fmus.model_description.UNITS")
        unit = ET.SubElement(node, "Unit", name=name)
        exps = dict(UNITS[name])
        attrs = {k: str(int(v)) for k, v in exps.items() if k != "factor"}
        if "factor" in exps:
            attrs["factor"] = _fmt(exps["factor"])
        ET.SubElement(unit, "BaseUnit", attrs)
    return node


def guid_for(model_name: str, digest: str) -> str:
    """The FMU's GUID: a function of its model and source digest (reproducible builds)."""
    guid = uuid.uuid5(uuid.NAMESPACE_URL, f"semiactive-ftc/{model_name}/{digest}")
    return f"{{{guid}}}"


TOOL = "semiactive-ftc"  # VendorAnnotations tool name


def complete(xml_text: bytes, variables: tuple[Var, ...], *, description: str,
             digest: str, model_name: str, version: str,
             valid_step: tuple[float, float] | None = None) -> bytes:
    """Return the completed modelDescription.xml (deterministic for a given digest)."""
    root = ET.fromstring(xml_text)
    declared = {v.name: v for v in variables}

    root.set("description", description)
    root.set("version", version)
    root.set("guid", guid_for(model_name, digest))
    root.attrib.pop("generationDateAndTime", None)  # reproducible builds

    # Variables: description, unit, range; collect 1-based indices.
    index: dict[str, int] = {}
    model_variables = root.find("ModelVariables")
    for i, sv in enumerate(model_variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        if name not in declared:
            raise KeyError(f"{model_name}: variable {name!r} is not declared")
        v = declared[name]
        index[name] = i
        sv.set("description", v.description)
        typed = sv[0]
        if v.type == "Real":
            typed.set("unit", v.unit)
        if v.type in ("Real", "Integer"):
            fmt = _fmt if v.type == "Real" else (lambda x: str(int(x)))
            if v.min is not None:
                typed.set("min", fmt(v.min))
            if v.max is not None:
                typed.set("max", fmt(v.max))
    missing = set(declared) - set(index)
    if missing:
        raise KeyError(f"{model_name}: declared but not registered: {sorted(missing)}")

    # ModelStructure: outputs with their direct input dependencies; all outputs are
    # initial unknowns that depend on those inputs and on the declared parameters.
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        init_node = ET.SubElement(structure, "InitialUnknowns")
        for v in outputs:
            deps = [index[d] for d in v.depends]
            input_deps = [index[d] for d in v.depends if declared[d].causality == "input"]
            ET.SubElement(out_node, "Unknown", index=str(index[v.name]),
                          dependencies=" ".join(map(str, sorted(input_deps))))
            ET.SubElement(init_node, "Unknown", index=str(index[v.name]),
                          dependencies=" ".join(map(str, sorted(deps))))

    # Optional sections in schema order.
    for tag in ("UnitDefinitions", "DefaultExperiment", "VendorAnnotations"):
        for old in root.findall(tag):
            root.remove(old)
    root.append(_unit_definitions(v.unit for v in variables if v.type == "Real"))
    root.append(ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT))
    if valid_step is not None:
        vendor = ET.SubElement(root, "VendorAnnotations")
        tool = ET.SubElement(vendor, "Tool", name=TOOL)
        ET.SubElement(tool, "ValidStepSize", min=_fmt(valid_step[0]), max=_fmt(valid_step[1]))
    children = sorted(list(root), key=lambda e: _ORDER.index(e.tag))
    for child in list(root):
        root.remove(child)
    root.extend(children)

    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
