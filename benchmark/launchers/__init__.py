"""Launchers: where the runs of a suite execute (local process pool; Ray later)."""
