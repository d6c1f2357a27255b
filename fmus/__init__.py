"""The quarter car, its valve and the road, and the FMUs of all four components, in three floors:

- ``numerics/``: validation, fixed-step integrators, the compiled C kernels (``native/``);
- ``models/``: the pure physics (plant, valve, road); the controller (``controller/``) stands beside them;
- ``wrappers/``: the FMI 2.0 Co-Simulation FMUs, pythonfmu's and native C, and their builders.

Each floor imports only the floors below it (``tests/test_layers.py``); ``numerics`` and ``models`` know
nothing of FMI. The built FMUs are written to ``fmus/build/``.
"""
