"""The co-simulation engine: generic, it knows nothing of suspensions.

Any FMI 2.0 Co-Simulation system of an SSP: its files read and checked (``system``, ``system_check``,
``scenario``, ``archive``, ``loading``), its FMUs instantiated (``fmi``, ``execution``), stepped by an
algorithm (``master``, ``fixed_step``, ``adaptive``, ``algorithms``, ``slave_io``), recorded (``recorder``)
into a run folder (``runfolder``), stopped early by a signal (``stop_signals``), by ``cosimulation.simulate``;
what a caller knows of its models comes in as a ``domain.Domain``. Imports nothing of pneucosim's models
(``tests/test_layers.py``, ``tests/engine/test_engine.py``).
"""
