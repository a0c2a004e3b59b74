"""Closed-loop evaluation sweeps (issue 5): the journal, the executors, the sweep and its table."""
