"""The log of a stage, and its clean failure (:func:`stage`).

Every stage takes ``log=``: when given (as the workflow does), the stage's progress goes to that
file, and a failure is written there with its traceback; a problem with the input (any
``ValueError``: a :class:`calib.campaign.CampaignError` naming file and line, a fit that cannot
be made, …, or an ``OSError``) then raises ``SystemExit`` with one clean message instead (a
script run on its own prints it and exits with status 1). Without ``log``, exceptions propagate
as usual. The log receives the records of the thread that runs the stage only, so that stages
running at the same time in threads of one process each keep their own log.
"""

from __future__ import annotations

import functools
import logging
import os
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["stage"]

PathLike = str | os.PathLike[str]


class _ThisThread(logging.Filter):
    """Passes the records of the thread that created it, and none of Snakemake's own."""

    def __init__(self) -> None:
        super().__init__()
        self.thread = threading.get_ident()

    def filter(self, record: logging.LogRecord) -> bool:
        return record.thread == self.thread and not record.name.startswith("snakemake")


def stage(name: str) -> Callable:
    """Decorator: the ``log=`` behaviour described in the module docstring."""

    def decorate(func: Callable) -> Callable:
        @functools.wraps(func)
        def run(*args: Any, log: PathLike | None = None, **kwargs: Any) -> Any:
            if log is None:
                return func(*args, **kwargs)
            Path(log).parent.mkdir(parents=True, exist_ok=True)
            handler = logging.FileHandler(log, mode="w", encoding="utf-8")
            handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s", "%H:%M:%S"))
            # other stages may be running in other threads of this process, each with its handler
            handler.addFilter(_ThisThread())
            root = logging.getLogger()
            root.addHandler(handler)
            root.setLevel(logging.INFO)
            logging.captureWarnings(True)
            start, cpu = time.perf_counter(), time.thread_time()
            try:
                logging.getLogger("calib.stages").info("stage %s, calib %s", name, _code_version())
                result = func(*args, **kwargs)
                logging.getLogger("calib.stages").info(
                    "stage %s done in %.2f s (CPU %.2f s)", name, time.perf_counter() - start, time.thread_time() - cpu
                )
                return result
            except (ValueError, OSError) as exc:  # a problem with the input (or a file): say what, where
                from calib.messages import clean  # the one place that makes file content safe to print

                message = clean(str(exc) or type(exc).__name__)
                logging.getLogger("calib.stages").error(
                    "stage %s failed:\n%s\n\n%s", name, message, clean(traceback.format_exc())
                )
                # a script run on its own prints this and exits with 1; run_script reports it
                raise SystemExit(f"Error in stage {name}:\n{message}") from None
            except BaseException:
                logging.getLogger("calib.stages").error("stage %s failed:\n%s", name, traceback.format_exc())
                raise
            finally:
                root.removeHandler(handler)
                handler.close()

        return run

    return decorate


def _code_version() -> str:
    from calib.artifact import code_version

    return code_version()
