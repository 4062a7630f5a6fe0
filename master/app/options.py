"""Options and arguments that several subcommands share, each defined once."""

from __future__ import annotations

import argparse
import math

from fmus import DEFAULT_OUT

from ..scenarios import SCENARIOS

SCENARIO_HELP = ("bump: section 5 of the paper (LPV nominal vs LPV-FTC with a 50 %% leak, "
                 "healthy runs, passive c0 and c_min); bump_realistic: the same on the "
                 "Sensors FMU (estimator and controller on measurements only); "
                 "passive: the soft c_min damper "
                 "alone (F_req = 0), leaking and healthy; rough: 600 s of ISO 8608 "
                 "class D with alpha switching 1 <-> 0.3; rough_realistic: the same on the "
                 "Sensors FMU")
FMUS_HELP = (f"folder of the FMUs to run (default {DEFAULT_OUT}, built where stale; any "
             "other folder is used as it is, nothing is built into it)")
SET_HELP = ("start value of a parameter or unconnected input of any instance, "
            "INSTANCE.VARIABLE=VALUE, parsed with its declared type and checked against "
            "its range (repeatable; e.g. --set road.speed=50 --set fault.alpha0=0.7)")
RUN_SET_HELP = ("start value of a parameter or unconnected input, [RUN:]INSTANCE.VARIABLE="
                "VALUE, parsed with its declared type and checked against its range; "
                "without RUN: every run whose instance declares it, except the healthy "
                "runs' fault (they stay healthy); RUN: a run name or shell pattern "
                "(ftc_healthy:fault.alpha0=0.9, '*:fault.alpha0=0.7'); repeatable, applied "
                "in order; 'describe SCENARIO' lists what can be set")
ITERATE_HELP = ("resolve algebraic loops (cycles of direct feed-through, refused by "
                "default) by fixed-point iteration of the connections at every "
                "communication point, at most N passes; a loop that does not converge "
                "stops the run")
PORTABLE_HELP = ("FMUs that carry the Python runtime they need (libpython, standard "
                 "library, numpy; ~24 MB each) and run on a Linux x86_64 machine "
                 "without Python")
STRICT_HELP = ("refuse a communication step outside the range an FMU declares its "
               "results validated for (default: a warning)")


def _checked(text: str, parse, ok, must: str):
    """``parse(text)`` if it parses and ``ok`` holds for it, else the argparse error saying
    what it must be (argparse names the option)."""
    try:
        value = parse(text)
    except ValueError:
        value = None
    if value is None or not ok(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: must be {must}")
    return value


def seconds(text: str) -> float:
    """argparse type of a time or step in s: finite and > 0."""
    return _checked(text, float, lambda v: math.isfinite(v) and v > 0.0, "a finite time > 0 s")


def efficiency(text: str) -> float:
    """argparse type of a damper efficiency alpha: a number in [0, 1]."""
    return _checked(text, float, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")


def count(text: str) -> int:
    """argparse type of a number of passes: an integer >= 0."""
    return _checked(text, int, lambda v: v >= 0, "an integer >= 0")


def add_scenario(p: argparse.ArgumentParser) -> None:
    """The positional SCENARIO of ``run`` and ``order``."""
    p.add_argument("scenario", choices=sorted(SCENARIOS), help=SCENARIO_HELP)


def add_fmus(p: argparse.ArgumentParser, text: str = FMUS_HELP) -> None:
    """``--fmus DIR``: the folder of the FMUs (:func:`master.app.fmu_files.ensure_fmus`)."""
    p.add_argument("--fmus", default=None, help=text)


def add_set(p: argparse.ArgumentParser, text: str = SET_HELP) -> None:
    """``--set INSTANCE.VAR=VALUE``, repeatable (:mod:`master.scenarios.overrides`)."""
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.VAR=VALUE",
                   help=text)


def add_portable(p: argparse.ArgumentParser, text: str = PORTABLE_HELP) -> None:
    """``--portable``: FMUs that carry their Python runtime (:mod:`fmus.portable`)."""
    p.add_argument("--portable", action="store_true", help=text)


def add_iterate_loops(p: argparse.ArgumentParser) -> None:
    p.add_argument("--iterate-loops", type=count, default=0, metavar="N", help=ITERATE_HELP)


def add_strict(p: argparse.ArgumentParser) -> None:
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def add_quiet(p: argparse.ArgumentParser, text: str = "no progress output") -> None:
    p.add_argument("--quiet", action="store_true", help=text)
