"""``semiactive-ftc describe``: a scenario's runs and everything ``--set`` can set in them."""

from __future__ import annotations

import argparse

from .. import options

HEADER = ("variable", "type", "default", "range", "unit", "set by the scenario")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "describe", help="a scenario's runs and every variable --set can set in them",
        description="List the runs of a scenario and, per instance and FMU, every "
        "parameter and unconnected input --set can set: the FMU's declared type, default, "
        "range and unit, and the start values the scenario's runs give it.")
    options.add_scenario(p)
    options.add_fmus(p)
    p.add_argument("--descriptions", action="store_true",
                   help="add each variable's description from the FMU")
    p.set_defaults(func=run)


def _table(rows: list[tuple[str, ...]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def lines(scenario: str, runs: list, descriptions: bool = False) -> list[str]:
    from ...scenarios.settable import scenario_values, settable

    names = [r.name for r in runs]
    out = [f"Scenario {scenario} ({runs[0].config} configuration), {len(runs)} runs:"]
    out += [f"  {r.name}: {r.label}" for r in runs]
    pins = sorted({i for r in runs for i in r.pinned})
    out += ["", "--set [RUN:]INSTANCE.VARIABLE=VALUE (repeatable, in order). Without RUN: "
            "every run whose instance declares the variable"
            + (", except the runs that pin the instance (" + "; ".join(
                f"{i}: {', '.join(r.name for r in runs if i in r.pinned)}" for i in pins)
               + "): name them, e.g. RUN:... or '*:...'" if pins else "") + ". Default: the "
            "FMU's; '-': the scenario keeps it."]
    items = settable(runs)
    groups: dict[tuple[str, str], list] = {}
    for item in items:
        groups.setdefault((item.ref.partition(".")[0], item.model), []).append(item)
    for (inst, model), group in groups.items():
        where = [n for n in names if any(n in it.runs for it in group)]
        scope = "every run" if len(where) == len(names) else ", ".join(where)
        pinned = sorted({r for it in group for r in it.pinned}, key=names.index)
        pinned_text = f"; pinned in {', '.join(pinned)}" if pinned else ""
        out += ["", f"{inst} ({model}), in {scope}{pinned_text}:"]
        rows = [HEADER + (("description",) if descriptions else ())]
        for it in group:
            value = scenario_values(it, names) or "-"
            if len(it.runs) < len(where):  # connected in the others
                value += (f" (connected elsewhere: only as {it.runs[0]}:{it.ref})"
                          if len(it.runs) == 1 else f" (connected elsewhere: only as "
                          f"RUN:{it.ref}, RUN one of {', '.join(it.runs)})")
            rows.append((it.ref, it.type, it.default, it.range, it.unit, value)
                        + ((it.description,) if descriptions else ()))
        out += _table(rows)
    return out


def run(args: argparse.Namespace) -> int:
    from ...scenarios import SCENARIOS
    from ..fmu_files import ensure_fmus

    runs = SCENARIOS[args.scenario](ensure_fmus(args.fmus, quiet=True))
    print("\n".join(lines(args.scenario, runs, args.descriptions)))
    return 0
