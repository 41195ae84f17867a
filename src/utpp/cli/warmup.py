"""``utpp warmup``: compile the closed loops ahead of their first run."""

from __future__ import annotations

import argparse

from utpp.sim.warmup import warmup as run_warmup

__all__ = ["warmup"]


def warmup(args: argparse.Namespace) -> int:
    """Run ``utpp warmup [--all]``: one short run of each case, so numba compiles and caches
    its closed loop; one line per case with its time, then the total."""
    done = run_warmup(every=args.all, log=lambda line: print(line, flush=True))
    total = sum(seconds for _, seconds in done)
    print(f"{len(done)} cases ready in {total:.1f} s", flush=True)
    return 0
