"""The slave's offer to its FMU's C loader (fmus/loader/sftc_loader.c, "the fast path").

pythonfmu serves every fmi2GetReal / fmi2SetReal / fmi2DoStep by building Python lists,
calling the slave's method by name and scanning its log queue. At the end of its
``__init__`` a slave inside an FMU offers the loader a :class:`FastPathOffer`: the loader
reads its attributes once, when it adopts the offer after fmi2Instantiate or fmi2Reset,
and then answers fmi2GetReal of outputs from the cached outputs tuple, stores
fmi2SetReal of inputs into the slave's ``__dict__`` (then calls ``on_set`` if one of
``on_set_vrs`` was set), and calls ``do_step`` directly, forwarding its log lines, exactly
as ``get_real`` / ``set_real`` (fmus/slaves/variables.py) and pythonfmu do. Anything else
(another value reference, an unexpected type, an exception, a log message) takes
pythonfmu's path, with the same results. A loader that is not this FMU's (a host that
copied the library elsewhere) never gets the offer.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class FastPathOffer:
    """What the loader reads (by these names) to serve the per-step calls in C."""

    namespace: dict[str, Any]  # the slave's __dict__: inputs stored, the cache read here
    cache_key: str  # the namespace key of the outputs tuple (None there: to compute)
    compute_outputs: Callable[[], tuple[float, ...] | None]  # fills the cache (None: failed)
    output_vrs: tuple[int, ...]  # value reference of each entry of the outputs tuple
    input_names: dict[int, str]  # value reference -> namespace key, the Real inputs
    on_set: Callable[[], None] | None  # called after a set of one of on_set_vrs
    on_set_vrs: tuple[int, ...]
    log_queue: list  # pythonfmu's log queue of the slave
    do_step: Callable[[float, float], bool]  # the slave's bound do_step


def offer(library: Path, fast: FastPathOffer) -> None:
    """Hand ``fast`` to the FMU's loader ``library`` (already loaded by the host: the
    offer reaches the host's copy, with the GIL held); nothing if it is not there."""
    try:
        take = ctypes.PyDLL(str(library)).sftc_offer_instance
    except (OSError, AttributeError):
        return
    take.argtypes, take.restype = [ctypes.py_object], None
    take(fast)
