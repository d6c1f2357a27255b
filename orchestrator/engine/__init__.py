"""The co-simulation engine: generic, it knows nothing of suspensions.

Any FMI 2.0 Co-Simulation system of an SSP: its files read and checked (``system``, ``scenario``,
``archive``, ``loading``), its FMUs instantiated (``fmi``), stepped by an algorithm (``master``,
``slave_io``, ``adaptive``, ``algorithms``), recorded (``recorder``) into a run folder (``runfolder``), by
``cosimulation.simulate``; what a caller knows of its models comes in as a ``domain.Domain``. Imports
nothing of pneucosim's models (``tests/test_layers.py``, ``tests/engine/test_engine.py``).
"""
