"""The recorded signals of a run, in chunks: memory grows with what is recorded, by chunks,
and with a stream it stays bounded by one chunk whatever the run length."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from fmus.errors import MasterError

from .results import Result
from .slave import Slave
from .system import Connection

if TYPE_CHECKING:
    from .exchange import Port

CHUNK_BYTES = 4 * 2**20  # recorder chunk size


class Recorder:
    """The recorded signals, in chunks of :data:`CHUNK_BYTES`: nothing is allocated up
    front for the whole run, and with a ``stream`` each full chunk is handed to it (in the
    declared column order) instead of being kept. A row is the time and the ports' output
    buffer (every port's outputs in one array, read once per change, see
    :class:`~master.engine.exchange.Port`) copied at once; the declared columns are picked
    from it when a chunk is done."""

    def __init__(self, refs: list[str], slaves: dict[str, Slave], ports: dict[str, Port],
                 stream: Callable[[np.ndarray], None] | None = None):
        self.names = refs
        self._refs: list[tuple[Port, int]] = []
        readers: dict[str, Port] = {}
        for ref in refs:
            inst, var = Connection.split(ref)
            if inst not in slaves:
                raise MasterError(f"recorded signal {ref}: unknown instance {inst!r}")
            v = slaves[inst].variable(var)
            if v.type != "Real":
                raise MasterError(f"recorded signal {ref}: only Real signals are recorded")
            ports[inst].need(v.valueReference)
            self._refs.append((ports[inst], v.valueReference))
            readers.setdefault(inst, ports[inst])
        self.readers = list(readers.values())  # read before each row, in this order
        self._stream = stream
        self._done: list[np.ndarray] = []  # finished chunks, declared column order
        self.rows = 0  # rows recorded in all
        self.n = 0  # rows in the current chunk

    def freeze(self, buffer, n: int) -> None:
        """After the ports' freeze: the output buffer and each column's place in it."""
        self._buffer = np.frombuffer(buffer, count=n) if n else np.zeros(0)
        self._columns = np.array([0] + [1 + port.offset + port.index[vr]
                                        for port, vr in self._refs], dtype=np.intp)
        self.chunk_rows = max(16, CHUNK_BYTES // (8 * (n + 1)))
        self.table = np.full((self.chunk_rows, n + 1), np.nan)

    def record(self, t: float) -> None:
        for port in self.readers:
            port.read()
        self.row(t)

    def row(self, t: float) -> None:
        """A row from the output buffer as it is (every recorded port read)."""
        if self.n == self.chunk_rows:
            self._finish_chunk()
        row = self.table[self.n]
        row[0] = t
        row[1:] = self._buffer
        self.n += 1
        self.rows += 1

    def _finish_chunk(self) -> None:
        chunk = self.table[: self.n][:, self._columns]
        if self._stream is not None:
            self._stream(chunk)
        else:
            self._done.append(chunk)
        self.n = 0

    def result(self, metadata: dict) -> Result:
        """The recorded rows (with a ``stream``: only those not streamed yet, which the
        caller hands to the stream itself; ``metadata["rows"]`` counts them all)."""
        tail = self.table[: self.n][:, self._columns]
        table = np.concatenate(self._done + [tail]) if self._done else tail
        metadata = dict(metadata, rows=self.rows)
        return Result.from_table(self.names, table, metadata)
