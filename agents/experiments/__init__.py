"""Experiments beyond one evaluation: trials of a sweep on disk and evaluation on Ray
(the ``sweep`` extra); ``python -m agents.sweep`` is their command."""
