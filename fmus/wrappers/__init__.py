"""The FMU floor: each model wrapped as an FMI 2.0 Co-Simulation FMU, by pythonfmu (``slavebase`` and
the ``*_fmu.py`` scripts, packed by ``builder``) and natively in C (``fmu.c``, built by ``native_build``
from the C layout that ``layout`` writes); ``documentation`` and ``units`` write what the model
descriptions say. Over the models and the controller; nothing of the orchestrator."""
