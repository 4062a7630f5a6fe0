"""Waiting for a child process by the CPU time it has used, not by the wall clock: a
test that interrupts a run "well into it" must not depend on how loaded the machine is
(on a shared 2-core machine a fixed sleep of seconds can end while the child is still
importing)."""

from __future__ import annotations

import os
import subprocess
import time

_TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far [s] (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICK  # utime, stime (fields 14, 15)


def wait_cpu(p: subprocess.Popen, seconds: float, timeout: float = 300.0) -> None:
    """Return once ``p`` has used ``seconds`` of CPU time; fail if it ends first or does
    not get there within ``timeout`` seconds of wall time."""
    end = time.monotonic() + timeout
    while True:
        if p.poll() is not None:
            raise AssertionError(f"the process ended (exit {p.returncode}) before using "
                                 f"{seconds} s of CPU: {p.communicate()}")
        try:
            if cpu_seconds(p.pid) >= seconds:
                return
        except (FileNotFoundError, ProcessLookupError):
            continue  # just exited: poll() says so next time
        if time.monotonic() > end:
            raise AssertionError(f"the process used less than {seconds} s of CPU in "
                                 f"{timeout} s")
        time.sleep(0.05)
