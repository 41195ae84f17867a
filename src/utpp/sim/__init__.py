"""Simulation: experiment files, the batched closed loop, the real-time ``Tracker`` and
manoeuvres with cusps, with the per-run metrics and the files they write."""
