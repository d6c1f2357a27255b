"""The observer that records: ``Y`` at every k-th communication point, streamed to ``results.csv`` in exact
``repr`` (each value round-trips), flushed in blocks so that a killed run leaves whole lines; the one CSV
writer the reference uses too; and ``ResultsFile``, a results file's signals read back a few columns and a
block of rows at a time, so that what comes after a long run (metrics, figures, report) stays flat in memory.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping

import numpy as np

#: rows of a results file parsed at once by ``ResultsFile.blocks``
BLOCK_ROWS = 8192


def csv_header(names) -> str:
    """The first line of a results CSV: ``"time"`` and every recorded name, quoted."""
    return ",".join(['"time"'] + [f'"{n}"' for n in names]) + "\n"


def csv_rows(rows) -> str:
    """Rows of a results CSV (a 2-D array, time first): ``repr`` numbers, the shortest form that reads back
    bit for bit, so two runs of the same scenario give identical files."""
    lines = [",".join(map(repr, r.tolist())) for r in rows]
    return "\n".join(lines) + "\n" if lines else ""


#: the most a recorder with a file keeps in memory [bytes] (beyond it, the file alone holds the results)
MEMORY_LIMIT = 4 * 2**20


class Recorder:
    """Keeps chosen entries of ``Y`` every ``every`` steps and streams them to a CSV file as it goes.

    Rows are written with ``repr`` (shortest round-trip form), so a CSV read back is bit-identical and two
    runs of the same scenario give identical files. At most ``flush_rows`` rows are lost to a hard crash; an
    ordinary failure or interrupt flushes everything. Results larger than ``memory_limit`` bytes (default
    ``MEMORY_LIMIT``, 4 MiB: 18 s of the 28 default signals at 1 ms fit, 20 s do not) are not kept in memory
    at all, so memory stays flat however long the run; ``result()`` is then a ``ResultsFile`` that reads
    columns back from the file.
    """

    def __init__(
        self,
        path,
        names: list[str],
        index: list[int],
        every: int,
        n_rows: int,
        flush_rows: int = 500,
        memory_limit: int | None = None,
    ):
        self.path = path
        self.names = list(names)
        self.index = np.asarray(index, dtype=np.intp)
        self.every = every
        width = len(names) + 1
        limit = MEMORY_LIMIT if memory_limit is None else memory_limit
        self.keep = path is None or n_rows * width * 8 <= limit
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

    def result(self) -> Mapping:
        """Recorded signals as ``{"time": array, name: array, ...}``: a dict where they were kept in memory,
        else a ``ResultsFile`` over the file written (call after ``close``)."""
        if not self.keep:
            return ResultsFile(self.path, self.names, self.rows)
        d = self.data[: self.rows]
        out = {"time": d[:, 0]}
        out.update({n: d[:, i + 1] for i, n in enumerate(self.names)})
        return out


class ResultsFile(Mapping):
    """The signals of a results CSV (``"time"``, then each recorded name) read from the file when asked:
    ``results["plant.z_s"]`` parses that one column (nothing is kept: each access reads the file again);
    ``read(names)`` several in one pass; ``blocks(names)`` consecutive blocks of rows of a few columns, for
    work that streams. Values read back bit for bit (the file holds ``repr``). ``rows``: the number of rows
    (``None``: not known without reading the file)."""

    def __init__(self, path, names, rows: int | None = None):
        self.path, self.names, self.rows = path, ["time"] + list(names), rows
        self._index = {n: i for i, n in enumerate(self.names)}

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __contains__(self, name) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._index:
            raise KeyError(name)
        return self.read([name])[name]

    def __repr__(self) -> str:
        return f"ResultsFile({str(self.path)!r}, {len(self.names) - 1} signals, {self.rows} rows)"

    def read(self, names) -> dict:
        """``{name: array}`` of those ``names`` that the file has, in one pass."""
        names = [n for n in dict.fromkeys(names) if n in self._index]
        parts = {n: [] for n in names}
        for block in self.blocks(names):
            for n in names:
                parts[n].append(block[n])
        return {n: np.concatenate(p) if p else np.zeros(0) for n, p in parts.items()}

    def blocks(self, names, rows: int = BLOCK_ROWS) -> Iterator[dict]:
        """Consecutive blocks of at most ``rows`` rows, each ``{name: array}`` of those ``names`` the file
        has (all of them together make the columns); nothing where the file has no rows."""
        names = [n for n in dict.fromkeys(names) if n in self._index]
        cols = [self._index[n] for n in names]
        if not cols:
            return
        with open(self.path) as f:
            next(f, None)  # the header
            while True:
                lines = list(itertools.islice(f, rows))
                if not lines:
                    return
                d = np.loadtxt(lines, delimiter=",", usecols=cols, ndmin=2)
                yield {n: d[:, i].copy() for i, n in enumerate(names)}


def columns(signals: Mapping, names) -> dict:
    """``{name: array}`` of those ``names`` that ``signals`` has: taken from a dict, read in one pass from a
    ``ResultsFile``."""
    if isinstance(signals, ResultsFile):
        return signals.read(names)
    return {n: signals[n] for n in dict.fromkeys(names) if n in signals}


def blocks(signals: Mapping, names, rows: int = BLOCK_ROWS) -> Iterator[dict]:
    """``ResultsFile.blocks`` of any signals: a dict's columns come as one block (nothing where they are
    empty)."""
    if isinstance(signals, ResultsFile):
        yield from signals.blocks(names, rows)
        return
    block = {n: signals[n] for n in dict.fromkeys(names) if n in signals}
    if block and len(next(iter(block.values()))):
        yield block
