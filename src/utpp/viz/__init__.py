"""Seeing results: matplotlib figures, animations and the interactive HTML report."""
