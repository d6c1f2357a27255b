"""The co-simulation master, scenarios, the monolithic reference, metrics, reports and the command line.

Imports fmpy and the pure models; never pythonfmu (building FMUs goes through ``fmus.wrappers.builder``).
"""
