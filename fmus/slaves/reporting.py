"""How a slave reports what goes wrong, without ever raising out of an FMI callback
(pythonfmu turns a Python exception into fmi2Fatal).

A bad parameter, input or step is a *failure*: logged with status error (naming the
variable, its value and the allowed range), and the next fmi2DoStep returns fmi2Discard,
the only non-fatal error status pythonfmu offers. A call that is itself wrong (an unknown
value reference, a call in the wrong state, a communication point that is not the FMU's
time, a malformed FMU state) is *rejected*: logged with status error and the category
:data:`CALL_ERROR`, which makes the FMU's loader (fmus/loader/sftc_loader.c) return
fmi2Error for that call; it changes nothing in the instance.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

# Log category that makes the loader return fmi2Error for the current call.
CALL_ERROR = "logFmiCallError"


class Reporting:
    """The two ways a slave reports an error (module docstring)."""

    log_categories: ClassVar[dict[str, str]] = {
        **Fmi2Slave.log_categories,
        CALL_ERROR: "Errors that make the current FMI call return fmi2Error (wrong value "
                    "reference, state, communication point or FMU state).",
    }
    _error: str | None  # the persistent error of a failure, until reset or restored
    _values: tuple[float, ...] | None  # the output cache (variables.py)
    log: Callable[..., None]  # pythonfmu's Fmi2Slave.log (later in the MRO)

    def _fail(self, message: str) -> None:
        """Log an error; the next do_step returns fmi2Discard."""
        self._error = message
        self._values = None
        self.log(message, Fmi2Status.error)

    def _reject(self, message: str) -> None:
        """Log an error that makes the current FMI call return fmi2Error (through the
        loader, see :data:`CALL_ERROR`); the instance is left as it was."""
        self.log(message, Fmi2Status.error, CALL_ERROR)
