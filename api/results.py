"""What a run gives back, in memory or read from its folder: ``Result``; and a study's rows: ``Table``.

A run folder (``pneucosim run`` or ``reference``, or ``pneucosim.run(..., out=...)``) holds ``results.csv``
(a time column, then one column per recorded ``component.variable``), ``metrics.json`` and ``metadata.json``
(see docs/troubleshooting.md); ``read_run`` turns it back into the ``Result`` that made it.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .orchestrator.engine.errors import ScenarioError


@dataclass
class Result:
    """One run: its signals, metrics and metadata.

    Attributes
    ----------
    signals : mapping of str to numpy.ndarray
        ``"time"`` [s] and each recorded ``"component.variable"`` (SI units, as the FMUs declare them), one
        value per output interval. ``result["plant.z_s"]`` is ``result.signals["plant.z_s"]``. A dict of
        arrays in memory; for a long run written to a folder, a ``ResultsFile`` that reads each column from
        ``results.csv`` when asked (``run``'s ``out``).
    metrics : dict
        What ``metrics.json`` holds: ``rms_acceleration`` [m/s²], ``max_abs_rsd`` [-], ..., ``events``.
    metadata : dict
        What ``metadata.json`` holds: ``run`` (status, wall time), ``master`` or ``reference``, ``versions``,
        ``kernels`` (which compiled path each FMU ran).
    folder : pathlib.Path or None
        The run folder, where the run was written or read from.
    """

    signals: dict
    metrics: dict
    metadata: dict
    folder: Path | None = None
    scenario: object = field(default=None, repr=False)  #: the ``Scenario`` that ran (None when read back)

    @property
    def complete(self) -> bool:
        """True when the run reached its stop time."""
        return bool(self.metadata.get("run", {}).get("complete", False))

    @property
    def error(self) -> str | None:
        """Why the run stopped early, or None."""
        return self.metadata.get("run", {}).get("error")

    @property
    def name(self) -> str:
        """The scenario's name (and ``-reference`` for a monolithic reference)."""
        name = self.metadata.get("scenario", {}).get("name", "run")
        return f"{name}-reference" if "reference" in self.metadata else name

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"{name!r}: not recorded (recorded: {', '.join(self.signals)})") from None

    def to_frame(self):
        """The signals as a ``pandas.DataFrame`` indexed by time [s] (needs pandas, not a dependency)."""
        try:
            import pandas as pd  # optional: pandas is not a dependency
        except ImportError as exc:
            raise ImportError("Result.to_frame needs pandas: pip install pandas") from exc
        data = {k: v for k, v in self.signals.items() if k != "time"}
        return pd.DataFrame(data, index=pd.Index(self.signals["time"], name="time"))

    def __repr__(self) -> str:
        status = self.metadata.get("run", {}).get("status", "?")
        rms = self.metrics.get("rms_acceleration")
        what = f", rms_acceleration={rms:.4g} m/s²" if isinstance(rms, float) else ""
        samples = getattr(self.signals, "rows", None)  # a ResultsFile knows without reading the file
        if samples is None:
            samples = len(self.signals.get("time", ()))
        return f"Result({self.name!r}, {status}, {samples} samples, {len(self.signals) - 1} signals{what})"


def read_run(folder, signals=None) -> Result:
    """Read a run folder back into the ``Result`` that wrote it.

    Parameters
    ----------
    folder : str or os.PathLike
        A folder written by ``pneucosim run`` or ``pneucosim reference`` (or by ``run``/``reference`` with
        ``out=``), complete or not: an interrupted run's folder reads back what was recorded.
    signals : list of str, optional
        Read only these columns of ``results.csv`` (``"time"`` always comes with them; a name the file does
        not have is left out): a long run's file, read whole, takes about twice its size in memory.

    Returns
    -------
    Result
        The signals of ``results.csv`` (a last row cut short by a kill left out), ``metrics.json`` (empty
        where the run did not get to write it) and ``metadata.json``; ``scenario`` is None.

    Raises
    ------
    ScenarioError
        When ``folder`` holds no ``results.csv`` or ``metadata.json``, or they cannot be read.
    """
    folder = Path(folder)
    problems = [f"no {name}" for name in ("results.csv", "metadata.json") if not (folder / name).is_file()]
    if problems:
        raise ScenarioError(folder, [f"not a run folder: {', '.join(problems)}"])
    try:
        metadata = json.loads((folder / "metadata.json").read_text())
        metrics_file = folder / "metrics.json"
        metrics = json.loads(metrics_file.read_text()) if metrics_file.is_file() else {}
        signals = read_csv(folder / "results.csv", signals)
    except (OSError, ValueError) as exc:
        raise ScenarioError(folder, [f"cannot read the run folder: {exc}"]) from exc
    return Result(signals, metrics, metadata, folder)


def read_csv(path: Path, signals=None) -> dict:
    """``results.csv`` as name -> array; a last row cut short by a kill is left out. ``signals``: only these
    columns (and ``"time"``), read a block of rows at a time."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        names = next(rows, None)
        if not names:
            raise ValueError(f"{path}: empty")
        if signals is None:
            values = list(rows)
        else:
            width, wanted = len(names), set(signals)
            want = [i for i, n in enumerate(names) if n == "time" or n in wanted]
            names, parts, block = [names[i] for i in want], [], []
            for row in rows:
                block.append(row)
                if len(block) > _READ_BLOCK:  # the last row waits: it may be the one a kill cut short
                    parts.append(_columns(block[:-1], want))
                    block = block[-1:]
            if block and (len(block[-1]) != width or "" in block[-1]):
                block.pop()
            parts.append(_columns(block, want))
            data = np.concatenate(parts)
            return {name: data[:, i].copy() for i, name in enumerate(names)}
    if values and (len(values[-1]) != len(names) or "" in values[-1]):
        values.pop()  # the row a kill cut short (the recorder writes whole rows otherwise)
    data = np.array(values, dtype=float).reshape(len(values), len(names))
    return {name: data[:, i].copy() for i, name in enumerate(names)}


#: rows ``read_csv`` converts at once when it reads chosen columns
_READ_BLOCK = 8192


def _columns(rows: list, want: list) -> np.ndarray:
    """The ``want`` columns of ``rows`` as floats (``ValueError`` where a row is short)."""
    try:
        return np.array([[r[i] for i in want] for r in rows], dtype=float).reshape(len(rows), len(want))
    except IndexError:
        raise ValueError("a row of results.csv has too few values") from None


class Table:
    """A study's rows (``compare``, ``regress``, ``sweep``): one dict per row, the same keys in each.

    ``table.rows`` are the dicts; ``table.columns`` their keys; ``table.to_frame()`` a ``pandas.DataFrame``
    (needs pandas); ``str(table)`` a Markdown table; ``table.data`` the study's whole result (what its
    files are written from).
    """

    def __init__(self, rows: list[dict], *, title: str = "", data=None, folder: Path | None = None):
        self.rows, self.title, self.data, self.folder = rows, title, data, folder

    @property
    def columns(self) -> list[str]:
        out: list[str] = []
        for row in self.rows:
            out += [k for k in row if k not in out]
        return out

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, i):
        return self.rows[i]

    def column(self, name: str) -> np.ndarray:
        """One column as an array (NaN where a row has no value)."""
        return np.array([np.nan if r.get(name) is None else r[name] for r in self.rows], dtype=float)

    def to_frame(self):
        """The rows as a ``pandas.DataFrame`` (needs pandas, not a dependency)."""
        try:
            import pandas as pd  # optional: pandas is not a dependency
        except ImportError as exc:
            raise ImportError("Table.to_frame needs pandas: pip install pandas") from exc
        return pd.DataFrame(self.rows, columns=self.columns)

    def __str__(self) -> str:
        cols = self.columns
        lines = [f"| {' | '.join(cols)} |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in self.rows]
        return "\n".join(([f"**{self.title}**", ""] if self.title else []) + lines)

    def _repr_markdown_(self) -> str:  # notebooks render the table
        return str(self)

    def __repr__(self) -> str:
        return f"Table({self.title!r}, {len(self.rows)} rows, columns {self.columns})"


def _cell(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
