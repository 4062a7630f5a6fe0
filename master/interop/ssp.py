"""SSP 1.0 system files: write a :class:`~master.engine.system.System` as an ``.ssp`` archive and
read an ``.ssd`` / ``.ssp`` back (standard library XML only).

Written archive (``SystemStructure.ssd`` + ``resources/*.fmu``):

* one ``ssd:Component`` per instance, in stepping order, ``source="resources/X.fmu"``,
  with every parameter, connected input and output of the FMU as an ``ssd:Connector``
  (an unconnected input keeps its start value and is not listed: fmpy 0.3.32's
  ``simulate_ssp`` would invent a connection for it, reusing the previous one's source,
  and write 0.0 into it at every step);
* start values as a parameter binding, each in an ``ssv:ParameterSet`` named
  :data:`PARAMETER_SET` (inline ``ssd:ParameterValues``, or one ``resources/NAME.ssv`` file
  per instance with ``bindings="ssv"``). libcosim applies the first set of every component
  by default; Ecos applies a set only when asked by name (``--parameterSet initialValues``);
  OMSimulator and fmpy read both forms;
* ``ssd:DefaultExperiment`` with the start/stop time and two algorithm annotations:
  ``com.opensimulationplatform`` / ``osp:FixedStepAlgorithm baseStepSize`` (libcosim) and
  ``org.openmodelica`` / ``oms:SimulationInformation`` (OMSimulator, whose fixed-step master
  ``oms:FixedStepMaster stepSize`` is on the ``ssd:System``).

The document validates against the SSP 1.0 schema shipped with fmpy (``fmpy/ssp/schema``).
"""

from __future__ import annotations

import io
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from fmus.errors import SspError
from fmus.portable import is_portable

from ..engine import values
from ..engine.results import FILE_MODE
from ..engine.system import Connection, Instance, System

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

PARAMETER_SET = "initialValues"
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_ANNOTATION = "org.openmodelica"
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"


@dataclass
class Experiment:
    """``ssd:DefaultExperiment`` and the fixed communication step of the annotations."""

    start: float = 0.0
    stop: float | None = None
    step: float | None = None


def _q(tag: str) -> str:
    prefix, local = tag.split(":")
    return f"{{{NS[prefix]}}}{local}"


def _num(x: float) -> str:
    return repr(float(x))


def _sub(parent: ET.Element, tag: str, **attrib: str) -> ET.Element:
    return ET.SubElement(parent, _q(tag), attrib)


# -- writing --------------------------------------------------------------------------------


def _parameter_set(values: dict[str, float | bool | int], types: dict[str, str]) -> ET.Element:
    pset = ET.Element(_q("ssv:ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
    params = _sub(pset, "ssv:Parameters")
    for name, value in values.items():
        kind = types.get(name)
        if kind is None:
            raise SspError(f"start value {name!r}: the FMU has no such parameter or input")
        p = _sub(params, "ssv:Parameter", name=name)
        if kind == "Boolean":
            _sub(p, "ssv:Boolean", value="true" if value else "false")
        elif kind == "Integer":
            _sub(p, "ssv:Integer", value=str(int(value)))
        elif kind == "Real":
            _sub(p, "ssv:Real", value=_num(value))
        else:
            raise SspError(f"start value {name!r}: type {kind} is not supported")
    return pset


def _annotation(parent: ET.Element, kind: str) -> ET.Element:
    anns = _sub(parent, "ssd:Annotations")
    return _sub(anns, "ssc:Annotation", type=kind)


def system_to_ssd(system: System, step: float, stop: float, start: float = 0.0,
                  bindings: str = "inline") -> tuple[bytes, dict[str, bytes]]:
    """The SSD document of ``system`` and the ``.ssv`` files it refers to (path -> bytes).

    FMU sources are written as ``resources/<file name>``; the FMUs must exist (their
    modelDescription gives the connectors and the types of the start values).
    """
    if bindings not in ("inline", "ssv"):
        raise SspError(f"bindings {bindings!r}: choose 'inline' or 'ssv'")
    if not (math.isfinite(step) and step > 0 and math.isfinite(stop) and stop > start):
        raise SspError(f"experiment start {start}, stop {stop}, step {step} is not valid")
    root = ET.Element(_q("ssd:SystemStructureDescription"), {"name": system.name,
                                                              "version": "1.0"})
    sys_el = _sub(root, "ssd:System", name=system.name,
                  description="semiactive-ftc co-simulation system")
    elements = _sub(sys_el, "ssd:Elements")
    extra: dict[str, bytes] = {}
    connected = {c.dst for c in system.connections}
    for inst in system.instances:
        md = read_model_description(str(inst.fmu), validate=False)
        comp = _sub(elements, "ssd:Component", name=inst.name, type=FMU_MIME,
                    source=f"resources/{Path(inst.fmu).name}")
        conns = _sub(comp, "ssd:Connectors")
        types: dict[str, str] = {}
        for v in md.modelVariables:
            if v.causality not in ("parameter", "input", "output"):
                continue
            if v.type not in ("Real", "Integer", "Boolean", "String"):
                continue
            if v.causality == "input" and f"{inst.name}.{v.name}" not in connected:
                types[v.name] = v.type  # may still get a start value
                continue
            c = _sub(conns, "ssd:Connector", name=v.name, kind=v.causality)
            if v.description:
                c.set("description", v.description)
            _sub(c, f"ssc:{v.type}")
            if v.causality in ("parameter", "input"):
                types[v.name] = v.type
        if inst.start_values:
            pset = _parameter_set(inst.start_values, types)
            pbs = _sub(comp, "ssd:ParameterBindings")
            if bindings == "inline":
                pb = _sub(pbs, "ssd:ParameterBinding")
                _sub(pb, "ssd:ParameterValues").append(pset)
            else:
                path = f"resources/{inst.name}.ssv"
                _sub(pbs, "ssd:ParameterBinding", source=path,
                     type="application/x-ssp-parameter-set")
                extra[path] = _to_bytes(pset)
    if system.connections:
        cons = _sub(sys_el, "ssd:Connections")
        for c in system.connections:
            s_inst, s_var = Connection.split(c.src)
            d_inst, d_var = Connection.split(c.dst)
            _sub(cons, "ssd:Connection", startElement=s_inst, startConnector=s_var,
                 endElement=d_inst, endConnector=d_var)
    oms = _annotation(sys_el, OMS_ANNOTATION)
    info = _sub(_sub(oms, "oms:Annotations"), "oms:SimulationInformation")
    _sub(info, "oms:FixedStepMaster", description="oms-ma", stepSize=_num(step))

    exp = _sub(root, "ssd:DefaultExperiment", startTime=_num(start), stopTime=_num(stop))
    anns = _sub(exp, "ssd:Annotations")
    osp = _sub(anns, "ssc:Annotation", type=OSP_ANNOTATION)
    alg = _sub(osp, "osp:Algorithm")
    _sub(alg, "osp:FixedStepAlgorithm", baseStepSize=_num(step))
    oms = _sub(anns, "ssc:Annotation", type=OMS_ANNOTATION)
    _sub(_sub(oms, "oms:Annotations"), "oms:SimulationInformation",
         resultFile=f"{system.name}_res.csv", loggingInterval="0", bufferSize="1")
    return _to_bytes(root), extra


def _to_bytes(el: ET.Element) -> bytes:
    ET.indent(el)
    buf = io.BytesIO()
    ET.ElementTree(el).write(buf, encoding="UTF-8", xml_declaration=True)
    return buf.getvalue()


def write(system: System, out: Path, step: float, stop: float, start: float = 0.0,
          bindings: str = "inline") -> Path:
    """Write ``system`` as a self-contained ``.ssp`` archive at ``out`` (atomically)."""
    out = Path(out)
    ssd, extra = system_to_ssd(system, step, stop, start, bindings)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    os.fchmod(fd, FILE_MODE)  # the usual mode of a new file, not mkstemp's 0600
    try:
        with open(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_NAME, ssd)
            done: set[str] = set()
            for inst in system.instances:
                name = Path(inst.fmu).name
                if name not in done:  # a portable FMU's runtime is deflated already
                    zf.write(inst.fmu, f"resources/{name}", zipfile.ZIP_STORED
                             if is_portable(Path(inst.fmu)) else zipfile.ZIP_DEFLATED)
                    done.add(name)
            for path, data in extra.items():
                zf.writestr(path, data)
        Path(tmp).replace(out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def scenario_system(scenario: str, mode: str, fmu_dir: Path, alpha: float = 0.5,
                    config: str = "paper") -> System:
    """The system of a scenario: ``bump`` (``mode`` nominal or ftc; ``config`` paper or
    realistic, with the Sensors FMU), ``passive`` (c_min) or ``passive_c0`` (PassiveDamper
    FMU with c0; no estimator or controller, the same in both configurations), with true
    damper efficiency ``alpha``."""
    from .. import scenarios

    if mode not in ("nominal", "ftc"):
        raise SspError(f"mode {mode!r}: choose 'nominal' or 'ftc'")
    if config not in scenarios.CONFIGS:
        raise SspError(f"config {config!r}: choose one of {', '.join(scenarios.CONFIGS)}")
    fmu_dir = Path(fmu_dir)
    if scenario == "bump":
        suffix = "" if config == "paper" else f"_{config}"
        return scenarios.bump_system(fmu_dir, alpha, mode == "ftc", f"bump_{mode}{suffix}",
                                     config)
    if scenario == "passive":
        return scenarios.passive_system(fmu_dir, alpha, "passive_cmin")
    if scenario == "passive_c0":
        from fmus.core.model import TABLE1

        return scenarios.passive_damper_system(fmu_dir, alpha, TABLE1.c0, "passive_c0")
    raise SspError(f"scenario {scenario!r} is not known; choose bump, passive or passive_c0")


SCENARIOS = ("bump", "passive", "passive_c0")


def export(scenario: str, mode: str = "ftc", out: Path | None = None,
           fmu_dir: Path | None = None, *, alpha: float = 0.5, step: float | None = None,
           stop: float | None = None, bindings: str = "inline",
           overrides: list[str] | dict | None = None, config: str = "paper",
           portable: bool = False) -> Path:
    """``semiactive-ftc export-ssp``: write the scenario's ``.ssp`` from the FMUs in
    ``fmu_dir`` (default: the build folder, or the portable one with ``portable``; the
    command line builds them first), by default
    ``results/ssp/SCENARIO[_MODE][_realistic][_portable].ssp`` under the current folder.
    ``overrides``: ``--set`` assignments (``INSTANCE.VAR=VALUE``, checked as for ``run``) in
    the start values; ``config``: paper or realistic (the bump with the Sensors FMU)."""
    from fmus import DEFAULT_OUT, DEFAULT_PORTABLE_OUT

    from ..scenarios import STEP, STOP_TIME

    fmu_dir = Path(fmu_dir) if fmu_dir is not None else (
        DEFAULT_PORTABLE_OUT if portable else DEFAULT_OUT)
    system = scenario_system(scenario, mode, fmu_dir, alpha, config)
    if overrides:
        from ..scenarios import overrides as ov

        ov.apply(system, ov.resolve(overrides, [system]))
    if out is None:
        stem = system.name if scenario == "bump" else scenario
        out = Path("results", "ssp", f"{stem}_portable.ssp" if portable else f"{stem}.ssp")
    return write(system, Path(out), STEP if step is None else step,
                 STOP_TIME if stop is None else stop, bindings=bindings)


# -- reading --------------------------------------------------------------------------------


def _value(el: ET.Element, where: str) -> float | bool | int | str:
    """The typed value of an ``ssv:Real|Integer|Boolean|String`` element, parsed strictly
    (:func:`master.engine.values.parse`); ``where`` names the component and parameter."""
    tag = el.tag.split("}")[-1]
    raw = el.get("value")
    if raw is None:
        raise SspError(f"{where}: ssv:{tag} has no value attribute")
    try:
        return values.parse(raw, tag)
    except ValueError as e:
        raise SspError(f"{where}: {e}") from None


def _parse_parameter_set(pset: ET.Element, component: str) -> dict[str, float | bool | int | str]:
    out: dict[str, float | bool | int | str] = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name", "")
        where = f"component {component!r}, parameter {name!r}"
        children = list(p)
        if not children:
            raise SspError(f"{where} has no value")
        out[name] = _value(children[0], where)
    return out


def _time(raw: str, what: str) -> float:
    try:
        return values.parse(raw, "Real")
    except ValueError as e:
        raise SspError(f"{what}: {e}") from None


def _experiment(root: ET.Element) -> Experiment:
    exp = Experiment()
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        exp.start = _time(de.get("startTime", "0"), "DefaultExperiment startTime")
        if de.get("stopTime") is not None:
            exp.stop = _time(de.get("stopTime"), "DefaultExperiment stopTime")
        fsa = de.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fsa is not None and fsa.get("baseStepSize"):
            exp.step = _time(fsa.get("baseStepSize"), "osp:FixedStepAlgorithm baseStepSize")
    if exp.step is None:
        fsm = root.find(".//oms:FixedStepMaster", NS)
        if fsm is not None and fsm.get("stepSize"):
            exp.step = _time(fsm.get("stepSize"), "oms:FixedStepMaster stepSize")
    return exp


def run_times(exp: Experiment, step: float | None, stop: float | None) -> tuple[float, float]:
    """(step, stop): the given ones, else the file's, else 1 ms and the bump's 6 s."""
    from ..scenarios import STEP, STOP_TIME

    step = step if step is not None else (exp.step or STEP)
    stop = stop if stop is not None else (exp.stop if exp.stop is not None else STOP_TIME)
    return step, stop


@dataclass(frozen=True)
class Limits:
    """What an untrusted archive may be: checked before anything is unpacked or parsed."""

    max_bytes: int = 512 * 2**20  # total unpacked size of the archive
    max_entries: int = 10_000  # entries in the archive
    max_ssd_bytes: int = 8 * 2**20  # the SystemStructure.ssd (and each .ssv)
    max_elements: int = 200_000  # XML elements in the .ssd (and each .ssv)


def _check_archive(zf: zipfile.ZipFile, path: Path, limits: Limits) -> None:
    infos = zf.infolist()
    if len(infos) > limits.max_entries:
        raise SspError(f"{path}: {len(infos)} entries, more than the limit of "
                       f"{limits.max_entries} (--max-archive-entries)")
    total = sum(i.file_size for i in infos)
    if total > limits.max_bytes:
        raise SspError(f"{path}: unpacks to {total / 2**20:.1f} MiB, more than the limit of "
                       f"{limits.max_bytes / 2**20:g} MiB (--max-archive-mb)")
    for i in infos:
        name = i.filename
        parts = Path(name).parts
        if name.startswith(("/", "\\")) or ".." in parts or ":" in name.split("/")[0]:
            raise SspError(f"{path}: entry {name!r} points outside the archive")
        if (i.external_attr >> 16) & 0o170000 == 0o120000:
            raise SspError(f"{path}: entry {name!r} is a symbolic link")


def _check_fmus(instances: list[Instance], limits: Limits) -> None:
    """Each FMU of an archive is an archive too, unpacked when it is instantiated: checked
    like the archive (entries, no entry outside it, no links) before anything reads it,
    and the FMUs together may unpack to at most ``limits.max_bytes``."""
    total = 0
    for fmu, name in {Path(i.fmu): i.name for i in reversed(instances)}.items():
        try:
            with zipfile.ZipFile(fmu) as zf:
                _check_archive(zf, fmu, limits)
                total += sum(i.file_size for i in zf.infolist())
        except zipfile.BadZipFile as e:
            raise SspError(f"component {name!r}: {str(fmu)!r} is not a readable FMU "
                           f"({e})") from None
        if total > limits.max_bytes:
            raise SspError(f"{fmu}: the FMUs unpack to {total / 2**20:.1f} MiB, more than "
                           f"the limit of {limits.max_bytes / 2**20:g} MiB (--max-archive-mb)")


def _parse_xml(path: Path, limits: Limits, what: str) -> ET.Element:
    """Parse a (possibly hostile) SSD/SSV file within the size and element limits."""
    size = path.stat().st_size
    if size > limits.max_ssd_bytes:
        raise SspError(f"{what} {path.name}: {size / 2**20:.1f} MiB, more than the limit of "
                       f"{limits.max_ssd_bytes / 2**20:g} MiB")
    count = 0
    try:
        for _ in ET.iterparse(path, events=("start",)):
            count += 1
            if count > limits.max_elements:
                raise SspError(f"{what} {path.name}: more than {limits.max_elements} XML "
                               "elements")
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise SspError(f"{what} {path.name}: not valid XML: {e}") from None


def _inside(base: Path, rel: str, what: str) -> Path:
    """``base / rel``, refused unless it stays inside ``base`` (no absolute path, no
    ``..`` out of it, no symbolic link out of it)."""
    if not rel or Path(rel).is_absolute() or rel.startswith(("/", "\\")) or "://" in rel:
        raise SspError(f"{what} {rel!r}: must be a path inside the system's folder")
    target = (base / rel).resolve()
    if not target.is_relative_to(base.resolve()):
        raise SspError(f"{what} {rel!r} points outside the system's folder {base}")
    return target


class _Source:
    """An unpacked .ssp (temporary folder) or the folder of an .ssd file."""

    def __init__(self, path: Path, workdir: Path | None, limits: Limits):
        path = Path(path)
        if not path.exists():
            raise SspError(f"{path}: no such file")
        if path.is_dir():
            self.dir, self.ssd = path, path / SSD_NAME
        elif zipfile.is_zipfile(path):
            target = Path(workdir) if workdir is not None else Path(
                tempfile.mkdtemp(prefix=f"{path.stem}_ssp_"))
            try:
                with zipfile.ZipFile(path) as zf:
                    _check_archive(zf, path, limits)
                    zf.extractall(target)
            except BaseException:  # a full disk, Ctrl-C: no partial folder left
                if workdir is None:
                    shutil.rmtree(target, ignore_errors=True)
                raise
            self.dir, self.ssd = target, target / SSD_NAME
        else:
            self.dir, self.ssd = path.parent, path
        if not self.ssd.is_file():
            raise SspError(f"{path}: no {SSD_NAME} in it")


def read(path: Path, workdir: Path | None = None,
         limits: Limits = Limits()) -> tuple[System, Experiment]:
    """Read an ``.ssp`` archive, an unpacked SSP folder or an ``.ssd`` file.

    An archive is unpacked into ``workdir`` (default: a new temporary folder, which the
    caller may delete after the run); FMU paths in the returned system point into it.
    Instances keep the document order (the stepping order of our master); start values
    come from each component's first parameter binding (inline or ``.ssv``); the recorded
    extra outputs are every output connector. Only flat systems of FMU components with
    plain connections are accepted. An archive is checked against ``limits`` before it is
    unpacked (size, entries, no entry outside it, no links), the SSD and every ``.ssv``
    before they are parsed (size, element count); FMU sources and ``.ssv`` files must
    lie inside the system's folder. Running an FMU runs its code with the user's rights:
    these checks keep an archive from reaching outside itself or exhausting the machine,
    they do not make a hostile FMU safe (docs/master.md, "Security").
    """
    src = _Source(Path(path), workdir, limits)
    root = _parse_xml(src.ssd, limits, "SSD")
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise SspError(f"{src.ssd}: root element is not ssd:SystemStructureDescription")
    if root.get("version") not in ("1.0", "2.0"):
        raise SspError(f"{src.ssd}: SSP version {root.get('version')!r} is not supported")
    sys_el = root.find("ssd:System", NS)
    if sys_el is None:
        raise SspError(f"{src.ssd}: no ssd:System")
    if sys_el.find("ssd:Elements/ssd:System", NS) is not None:
        raise SspError(f"{src.ssd}: nested systems are not supported")
    instances: list[Instance] = []
    outputs: list[str] = []
    for comp in sys_el.findall("ssd:Elements/ssd:Component", NS):
        name, source = comp.get("name"), comp.get("source")
        if not name or not source:
            raise SspError(f"{src.ssd}: a component lacks its name or source")
        kind = comp.get("type", FMU_MIME)
        if kind != FMU_MIME:
            raise SspError(f"component {name!r}: type {kind!r} is not an FMU")
        fmu = _inside(src.dir, source, f"component {name!r}: source")
        if not fmu.is_file():
            raise SspError(f"component {name!r}: source {source!r} not found")
        starts: dict = {}
        for pb in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if pb.get("prefix"):
                raise SspError(f"component {name!r}: parameter binding prefixes are not "
                               "supported")
            if pb.get("source"):
                ssv = _inside(src.dir, pb.get("source"), f"component {name!r}: parameter file")
                if not ssv.is_file():
                    raise SspError(f"component {name!r}: {pb.get('source')!r} not found")
                pset = _parse_xml(ssv, limits, f"component {name!r}: parameter file")
            else:
                pset = pb.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if pset is not None:
                starts = _parse_parameter_set(pset, name)
                break  # the first binding, as libcosim does by default
        instances.append(Instance(name, fmu, starts))
        outputs += [f"{name}.{c.get('name')}"
                    for c in comp.findall("ssd:Connectors/ssd:Connector", NS)
                    if c.get("kind") == "output"]
    _check_fmus(instances, limits)  # nothing has read them yet
    connections = []
    for c in sys_el.findall("ssd:Connections/ssd:Connection", NS):
        lt = c.find("ssc:LinearTransformation", NS)
        if lt is not None:
            try:
                factor = values.parse(lt.get("factor", "1"), "Real")
                offset = values.parse(lt.get("offset", "0"), "Real")
            except ValueError as e:
                raise SspError(f"connection {c.get('startElement')}.{c.get('startConnector')}"
                               f": linear transformation: {e}") from None
            if factor != 1 or offset:
                raise SspError("connections with a linear transformation are not supported")
        if c.find("ssc:BooleanMappingTransformation", NS) is not None or \
                c.find("ssc:IntegerMappingTransformation", NS) is not None:
            raise SspError("connections with a mapping transformation are not supported")
        connections.append(Connection(f"{c.get('startElement')}.{c.get('startConnector')}",
                                      f"{c.get('endElement')}.{c.get('endConnector')}"))
    name = sys_el.get("name") or root.get("name") or Path(path).stem
    return System(name, instances, connections, outputs), _experiment(root)


def simulate_file(path: Path, step: float | None = None, stop: float | None = None,
                  algorithm: str = "gauss-seidel", record: list[str] | None = None,
                  **kwargs):
    """``semiactive-ftc simulate SYSTEM.ssp``: run an SSP with our fmpy master.

    ``step`` / ``stop`` default to the file's annotations / DefaultExperiment (then 1 ms and
    the stop time of the bump scenario); ``record`` adds signals (inputs too) to the
    recorded ones. Returns the :class:`~master.engine.results.Result`.
    """
    from ..engine.cosim import simulate

    work = Path(tempfile.mkdtemp(prefix="ssp_run_"))
    try:
        system, exp = read(Path(path), work)
        system.outputs += [r for r in record or () if r not in system.outputs]
        step, stop = run_times(exp, step, stop)
        return simulate(system, stop, step, start_time=exp.start, algorithm=algorithm,
                        **kwargs)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def fmpy_parameter_set(path: Path):
    """The archive's start values as the one ``fmpy.ssp.ssd.ParameterSet`` that fmpy
    0.3.32's ``simulate_ssp(..., parameter_set=...)`` applies (it applies none by default,
    and only names prefixed with the component: ``plant.alpha``). Booleans become 1.0 /
    0.0, since it sets a Boolean to ``value != 0.0`` (the text "false" would be True)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(path))
    out = ParameterSet(name=PARAMETER_SET)
    for comp in ssd.system.elements:
        for binding in comp.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    q = Parameter(name=f"{comp.name}.{p.name}")
                    q.type = p.type
                    q.value = ((1.0 if str(p.value).lower() in ("true", "1") else 0.0)
                               if p.type == "Boolean" else p.value)
                    out.parameters.append(q)
    return out
