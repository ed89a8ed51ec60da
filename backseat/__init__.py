"""Backseat core: feedback, ReNeg losses, policy networks, datasets, training,
simulators and evaluation. Imports no web, database or queue code."""

__version__ = "0.1.0"
