"""The observer that records: ``Y`` at every k-th communication point, streamed to ``results.csv`` in exact
``repr`` (each value round-trips), flushed in blocks so that a killed run leaves whole lines; and the one CSV
writer the reference uses too."""

from __future__ import annotations

import numpy as np


def csv_header(names) -> str:
    """The first line of a results CSV: ``"time"`` and every recorded name, quoted."""
    return ",".join(['"time"'] + [f'"{n}"' for n in names]) + "\n"


def csv_rows(rows) -> str:
    """Rows of a results CSV (a 2-D array, time first): ``repr`` numbers, the shortest form that reads back
    bit for bit, so two runs of the same scenario give identical files."""
    lines = [",".join(map(repr, r.tolist())) for r in rows]
    return "\n".join(lines) + "\n" if lines else ""


class Recorder:
    """Keeps chosen entries of ``Y`` every ``every`` steps and streams them to a CSV file as it goes.

    Rows are written with ``repr`` (shortest round-trip form), so a CSV read back is bit-identical and two
    runs of the same scenario give identical files. At most ``flush_rows`` rows are lost to a hard crash; an
    ordinary failure or interrupt flushes everything. Results larger than ``memory_limit`` bytes are not
    kept in memory at all (memory stays flat however long the run); ``result()`` then reads the file back.
    """

    def __init__(
        self,
        path,
        names: list[str],
        index: list[int],
        every: int,
        n_rows: int,
        flush_rows: int = 500,
        memory_limit: int = 64 * 2**20,
    ):
        self.path = path
        self.names = list(names)
        self.index = np.asarray(index, dtype=np.intp)
        self.every = every
        width = len(names) + 1
        self.keep = path is None or n_rows * width * 8 <= memory_limit
        self.data = np.empty((n_rows if self.keep else flush_rows, width))
        self.rows = 0  #: rows observed
        self._written = 0  #: rows written to the file
        self._base = 0  #: row number of data[0] (streaming mode)
        self._flush_rows = flush_rows
        self._file = open(path, "w") if path is not None else None
        if self._file:
            # the header reaches the disk at once: a run killed before its first flush still has it
            self._file.write(csv_header(self.names))
            self._file.flush()

    def observe(self, n: int, t: float, Y: np.ndarray):
        if n % self.every:
            return
        row = self.data[self.rows - self._base]
        row[0] = t
        Y.take(self.index, out=row[1:])
        self.rows += 1
        if self._file and self.rows - self._written >= self._flush_rows:
            self.flush()

    def flush(self):
        if not self._file:
            return
        text = csv_rows(self.data[self._written - self._base : self.rows - self._base])
        if text:
            self._file.write(text)
            self._file.flush()
        self._written = self.rows
        if not self.keep:
            self._base = self.rows

    def close(self):
        self.flush()
        if self._file:
            self._file.close()
            self._file = None

    def result(self) -> dict:
        """Recorded signals as ``{"time": array, name: array, ...}``."""
        if self.keep:
            d = self.data[: self.rows]
        else:
            d = np.loadtxt(self.path, delimiter=",", skiprows=1, ndmin=2)
        out = {"time": d[:, 0]}
        out.update({n: d[:, i + 1] for i, n in enumerate(self.names)})
        return out
