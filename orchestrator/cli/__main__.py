"""``python -m pneucosim.orchestrator.cli``: the command line, as the console script runs it."""

from .main import entry

entry()
