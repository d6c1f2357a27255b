"""The ``pneucosim`` command line, over the Python API: ``main`` parses the arguments and runs one
sub-command (``commands``: one scenario, its reference, comparisons and exports; ``commands_cluster``:
sweeps and tunings, on Dask or here). ``python -m pneucosim.orchestrator.cli`` runs it too.

Light on import: the console script imports this package before ``entry`` runs.
"""

from .main import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, entry, main, make_parser

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "entry", "main", "make_parser"]
