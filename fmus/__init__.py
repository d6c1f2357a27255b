"""Pure physics of the pneumatic quarter car, its valve and the road, plus their FMU wrappers.

The modules ``plant``, ``valve``, ``road``, ``integrators`` and ``validation`` are pure: they import only
the standard library, numpy and scipy, and know nothing of FMI. The ``*_fmu.py`` scripts and ``slavebase``
wrap them as FMI 2.0 Co-Simulation FMUs with pythonfmu; ``builder`` packs those FMUs.
"""
