"""A run's quick exit: what the workflow does last, once the scheduler has stopped."""

from __future__ import annotations

import gc
import threading

__all__ = ["quick_exit"]


def quick_exit() -> None:
    """Make the process's exit quick (called by the Snakefile's onsuccess and onerror).

    - Cancel the timers Snakemake's job rate limiter (--max-jobs-per-timespan, 100/1s) starts
      at every scheduling round: each is a thread Python waits for at exit (up to 1 s), and
      none has anything left to wake.
    - Freeze the garbage collector's objects: at exit Python would search the millions of
      objects of the DAG, pandas, scipy, plotly … for cycles once more, ~0.8 s, only to free
      memory the process is about to give back (every output is written and closed by now).
    """
    gc.freeze()
    for thread in threading.enumerate():
        function = getattr(thread, "function", None)
        if isinstance(thread, threading.Timer) and "_schedule_reevalutation" in getattr(function, "__qualname__", ""):
            thread.cancel()
