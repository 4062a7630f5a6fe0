"""What pythonfmu 0.7.0 gets wrong, contained (docs/models.md, "pythonfmu 0.7.0 behaviour we
contain"): the entry module's dict it frees, the double free at process exit, the GUID it
never passes on, and the Integer/Boolean/String accessors that raise (which would become
fmi2Fatal)."""

from __future__ import annotations

import ctypes
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pythonfmu import Boolean, Fmi2Slave, Integer, String

from .reporting import Reporting

T = TypeVar("T")

# pythonfmu 0.7.0's loader (findClass in PySlaveInstance.cpp) calls Py_DECREF on the
# *borrowed* dict of the FMU's entry module at every fmi2Instantiate. Unbalanced, the
# second instance of an FMU in one process finds a freed module dict ("module has no
# attribute ..."). The entry script holds one extra reference to its own globals, and
# every instance adds one here, so the count never reaches zero.
_ENTRY_DICT_REFS: list[dict] = []

# pythonfmu 0.7.0 (Linux) keeps its interpreter state in a static shared_ptr and resets it
# again from an __attribute__((destructor)) that runs at exit *after* the static has been
# destroyed: a double free, "corrupted double-linked list", SIGABRT at process exit. Its
# libraries are never unloaded (fmi2FreeInstance + dlclose keep them mapped), so each
# library's own `finalizePythonInterpreter` is registered as a C exit handler (pinned so
# the pointer stays valid): registered after the library's static destructors, it runs
# before them and leaves nothing for the late destructor to free twice.
_EXIT_HANDLERS: dict[str, object] = {}


def hold_entry_dict(module_name: str) -> None:
    """One more reference to the entry module's dict, for the one pythonfmu takes."""
    entry = sys.modules.get(module_name)
    if entry is not None:
        _ENTRY_DICT_REFS.append(vars(entry))


def finalize_before_exit(library: Path) -> None:
    """Register ``library``'s (pythonfmu's, the one the host loaded) own
    ``finalizePythonInterpreter`` as a C exit handler, once per library; nothing if the
    library is not there (not an extracted FMU, e.g. the build instantiating the class)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        key = str(library.resolve(strict=True))
    except OSError:
        return
    if key in _EXIT_HANDLERS:
        return
    handle = ctypes.CDLL(key)  # the library the host loaded; keeps it mapped until exit
    finalize = getattr(handle, "finalizePythonInterpreter", None)
    if finalize is None:
        return
    cxa_atexit = ctypes.CDLL(None).__cxa_atexit
    cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    cxa_atexit.restype = ctypes.c_int
    if cxa_atexit(ctypes.cast(finalize, ctypes.c_void_p), None, None) == 0:
        _EXIT_HANDLERS[key] = handle


def guid_mismatch(model_description: Path, built: str) -> str | None:
    """pythonfmu never sees the GUID the host passes to fmi2Instantiate; what can be
    checked is that the FMU's modelDescription.xml (the one the host read it from) is the
    one built with this code. The reason it is not, or None (also when there is no file
    to compare with: not an extracted FMU)."""
    try:
        text = model_description.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    found = re.search(r'\bguid="([^"]*)"', text)
    if found is not None and found.group(1) == built:
        return None
    return (f"GUID mismatch: modelDescription.xml declares "
            f"{found.group(1) if found else 'no guid'!r}, this FMU's code was built for "
            f"{built!r}: the archive mixes files of different builds")


class SafeAccess(Reporting):
    """Integer, Boolean and String access: pythonfmu's versions raise on an unknown value
    reference or a type mismatch (which would become fmi2Fatal) and index its dict with
    the wrapped-around number; every reference is checked first, so nothing is set
    unless all are valid."""

    vars: dict[int, Any]
    _describe_vr: Callable[[Any, str], str]  # variables.py

    def _safe(self, function: str, kind: type, vrs: list[int], call: Callable[[], T],
              fallback: T) -> T:
        bad = [vr for vr in vrs if not (isinstance(vr, int) and vr >= 0
                                        and isinstance(self.vars.get(vr), kind))]
        if bad:
            self._reject(f"{function}: {self._describe_vr(bad[0], kind.__name__)}")
            return fallback
        try:
            return call()
        except Exception as e:
            self._fail(f"{function}: {type(e).__name__}: {e}")
            return fallback

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._safe("fmi2GetInteger", Integer, vrs,
                          lambda: Fmi2Slave.get_integer(self, vrs), [0] * len(vrs))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._safe("fmi2GetBoolean", Boolean, vrs,
                          lambda: Fmi2Slave.get_boolean(self, vrs), [False] * len(vrs))

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._safe("fmi2GetString", String, vrs,
                          lambda: Fmi2Slave.get_string(self, vrs), [""] * len(vrs))

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._values = None
        self._safe("fmi2SetInteger", Integer, vrs,
                   lambda: Fmi2Slave.set_integer(self, vrs, values), None)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._values = None
        self._safe("fmi2SetBoolean", Boolean, vrs,
                   lambda: Fmi2Slave.set_boolean(self, vrs, values), None)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._values = None
        self._safe("fmi2SetString", String, vrs,
                   lambda: Fmi2Slave.set_string(self, vrs, values), None)
