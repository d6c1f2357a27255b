"""Where the monolithic reference's outputs go: computed from its solution a block of rows at a time
(``output_blocks``), written to ``results.csv``, handed to observers and kept where they fit (``Outputs``),
and the file its states spill to where they do not (``Spill``)."""

from __future__ import annotations

import mmap
import tempfile
from pathlib import Path

import numpy as np

from ..engine import recorder
from .closed_loop import ClosedLoop


class Spill:
    """A file-backed array for the compiled DOP853's states: an unlinked temporary file in ``folder`` (the
    system's temporary folder where None), mapped; ``release()`` lets the pages written so far go from this
    process's memory (they stay in the file and come back when read), so a long solve's trajectory does not
    sit in memory. Linux (``madvise``); elsewhere ``release`` does nothing."""

    def __init__(self, folder=None):
        self._file = tempfile.TemporaryFile(dir=folder, prefix=".reference-states-")
        self._map = None

    def array(self, rows: int, n: int) -> np.ndarray:
        size = max(rows * n * 8, mmap.PAGESIZE)
        self._file.truncate(size)
        self._map = mmap.mmap(self._file.fileno(), size)
        return np.frombuffer(self._map, dtype=float, count=rows * n).reshape(rows, n)

    def release(self) -> None:
        if self._map is not None and hasattr(self._map, "madvise") and hasattr(mmap, "MADV_DONTNEED"):
            self._map.madvise(mmap.MADV_DONTNEED)

    def close(self) -> None:
        """Close the file (the mapping goes with the last array that views it)."""
        self._map = None
        self._file.close()


#: output rows computed at once (each a dict of every output while its block is built)
BLOCK_ROWS = 4096


def output_blocks(loop: ClosedLoop, names, ts, Xs, rows: int = BLOCK_ROWS):
    """The recorded outputs of the solution ``(ts, Xs)``, blocks of at most ``rows`` rows, each
    ``{"time": array, name: array, ...}`` (an array as ``np.array`` makes it of the block's values)."""
    counters = loop.iter_event_counters(ts, Xs)
    for start in range(0, len(ts), rows):
        end = min(len(ts), start + rows)
        outs = [loop.outputs(ts[k], Xs[k], next(counters)) for k in range(start, end)]
        block = {"time": np.asarray(ts[start:end])}
        for name in names:
            block[name] = np.array([r[name] for r in outs])
        yield block


class Outputs:
    """Where a solve's outputs go, a block of rows at a time (``feed``): ``results.csv`` in ``out_dir``
    (written from ``open`` to ``close``), each of ``observers`` (None: none), the signals in memory where
    ``keep`` (``signals``); ``spill`` (the states' file, or None) lets each block's states go once fed, and
    is closed with the file."""

    def __init__(self, names: list, out_dir: Path | None, keep: bool, observers: tuple, spill):
        self.names, self.out_dir, self.keep, self.spill = names, out_dir, keep, spill
        self.observers = [o for o in observers if o is not None]
        self.parts = {n: [] for n in ["time", *names]}
        self.csv = None

    def open(self) -> None:
        if self.out_dir is not None:
            self.csv = open(self.out_dir / "results.csv", "w")
            self.csv.write(recorder.csv_header(self.names))

    def feed(self, block: dict) -> None:
        if self.csv is not None:
            self.csv.write(recorder.csv_rows(np.column_stack([np.asarray(block[n], dtype=float)
                                                              for n in ["time", *self.names]])))  # fmt: skip
        for observe in self.observers:
            observe(block)
        if self.keep:
            for n, v in block.items():
                self.parts[n].append(v)
        if self.spill is not None:
            self.spill.release()

    def close(self) -> None:
        if self.csv is not None:
            self.csv.close()
        if self.spill is not None:
            self.spill.close()

    def signals(self, ts):
        """The result's ``signals``: a dict where kept, else a ``ResultsFile`` over ``results.csv`` (``{}``
        without ``out_dir``); the blocks kept are let go."""
        parts, self.parts = self.parts, None
        if self.keep:
            signals = {"time": np.concatenate(parts["time"]) if parts["time"] else np.asarray(ts)}
            for name in self.names:
                signals[name] = np.concatenate(parts[name]) if parts[name] else np.zeros(0)
            return signals
        if self.out_dir is not None:
            return recorder.ResultsFile(self.out_dir / "results.csv", self.names, len(ts))
        return {}
