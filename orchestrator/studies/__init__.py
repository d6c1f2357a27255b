"""The studies: pneucosim's domain on the engine (``cosim``, ``models``), the monolithic reference
(``closed_loop``, ``reference``), regression, comparison, metrics and reports, sweeps and tunings on Dask
(``sweep``, ``tune``, ``tasks``), and the generated parts of the documentation. They know the suspension;
the engine below them does not.
"""
