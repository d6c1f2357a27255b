"""The numerics floor: parameter and state validation (``validation``), the fixed-step integrators
(``integrators``) and the compiled kernels (``native``). It imports nothing of pneucosim above it."""
