"""Typed FMI 2.0 values from text and from Python: strict and range-checked.

One rule for every reader (SSD/SSV files, the command line, sweep specs) and for every
value set on an FMU: a Real is a plain finite decimal number (no ``0_5``, no hex, no
``nan``), an Integer a plain decimal integer within int32 (FMI 2.0 ``fmi2Integer``), a
Boolean ``true``/``false`` (or ``1``/``0``); a value of the wrong type is refused, never
converted behind the user's back (a Boolean is not the Real 1.0).
"""

from __future__ import annotations

import math
import re

INT32 = (-(2**31), 2**31 - 1)
TYPES = ("Real", "Integer", "Boolean", "String")
_REAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\Z")
_INT = re.compile(r"[+-]?\d+\Z")


def parse(text: str, type_: str) -> float | int | bool | str:
    """The value of ``text`` as FMI type ``type_``; ValueError with the rule if invalid."""
    if type_ == "String":
        return text
    t = text.strip()
    if type_ == "Real":
        if not _REAL.match(t):
            raise ValueError(f"{text!r} is not a Real (a decimal number such as 0.5 or 1e-3)")
        x = float(t)
        if not math.isfinite(x):
            raise ValueError(f"{text!r} overflows a Real (IEEE double)")
        return x
    if type_ == "Integer":
        if not _INT.match(t):
            raise ValueError(f"{text!r} is not an Integer (a decimal integer such as 42)")
        return _int32(int(t))
    if type_ == "Boolean":
        if t not in ("true", "false", "1", "0"):
            raise ValueError(f"{text!r} is not a Boolean (true or false)")
        return t in ("true", "1")
    raise ValueError(f"type {type_!r} is not supported (one of {', '.join(TYPES)})")


def _int32(n: int) -> int:
    if not INT32[0] <= n <= INT32[1]:
        raise ValueError(f"{n} is outside the Integer (int32) range [{INT32[0]}, {INT32[1]}]")
    return n


def coerce(value: object, type_: str) -> float | int | bool | str:
    """``value`` (from Python, JSON or TOML) as FMI type ``type_``; ValueError if it is of
    another type (a String for a Real included) or out of range. Text to be read as a
    number is given to :func:`parse` first."""
    if isinstance(value, str) and type_ != "String":
        raise ValueError(f"{value!r} is a String, not a{'n' if type_[0] in 'AEIOU' else ''} "
                         f"{type_} (text from the command line or a file is read with parse)")
    if type_ == "Real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{value!r} is not a Real")
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"{value!r} is not a finite Real")
        return x
    if type_ == "Integer":
        if isinstance(value, bool):
            raise ValueError(f"{value!r} is a Boolean, not an Integer")
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise ValueError(f"{value!r} is not an Integer")
        return _int32(value)
    if type_ == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise ValueError(f"{value!r} is not a Boolean (true or false)")
    if type_ == "String":
        if not isinstance(value, str):
            raise ValueError(f"{value!r} is not a String")
        return value
    raise ValueError(f"type {type_!r} is not supported (one of {', '.join(TYPES)})")
