# Rule: the planners are pure: no I/O, no clock, randomness handed in (docs/planning.md).
"""Allocators, TSP ordering and inspection executors for the archaeology mission."""
