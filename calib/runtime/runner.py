"""A rule's job: its script run in a thread of the Snakemake process, or in a forked process.

The workflow runs its jobs in the Snakemake process itself (``run:`` rules), so that Python
and the libraries start once per run rather than once per job: :func:`run_script` executes the
rule's ``workflow/scripts/<rule>.py`` with the job as its ``snakemake`` object, and turns a
stage's clean failure into a :class:`StageError` for Snakemake to report (the message, no
traceback). With :func:`use_processes`, jobs run in processes forked from a fork server that
has the stages' imports loaded, each on its own core.
"""

from __future__ import annotations

import contextlib
import functools
import os
import runpy
import threading
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import Any

__all__ = ["PRELOAD", "JobList", "StageCrash", "StageError", "run_script", "use_processes"]

PathLike = str | os.PathLike[str]


class StageError(Exception):
    """A stage of a workflow job stopped on a problem with its input; the message says what and
    where (``Error in stage <name>:`` and the file, line or key), for Snakemake to print."""


@functools.cache
def _one_blas_thread() -> None:
    # Jobs running in threads of one process share its cores; on matrices this small, BLAS's own
    # threads spin and make a fit several times slower (the end-effector fit 3 s -> 10 s on 2
    # busy cores). One thread each, for the whole process, as Snakemake gives a script: job
    # (OPENBLAS_NUM_THREADS = its threads, 1); numpy was loaded before: too late for the variable.
    # scipy has its own OpenBLAS, loaded with scipy.linalg: load it first, so that the limit
    # reaches it too.
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


#: modules the stage processes start with (imported once, by the fork server): what most stages
#: import. Not the recording's rerun-sdk, whose native threads must not be forked.
PRELOAD = (
    "calib.stages",
    "calib.artifact",
    "calib.campaign",
    "calib.identify",
    "calib.identify.endeffector",
    "calib.iso.assess",
    "calib.report.html",
    "scipy.linalg",
    "scipy.optimize",
    "scipy.spatial.transform",
    "threadpoolctl",
    "calib.runtime.preload",
    "calib.report.preload",
)
#: the multiprocessing context jobs run in (:func:`use_processes`); None: in the calling thread
_PROCESSES: Any = None


def use_processes(enabled: bool = True) -> None:
    """Run the jobs of :func:`run_script` in processes forked from a fork server, or not.

    Jobs in threads of one process take turns at Python's global interpreter lock, so two
    cores do little more than one. A fork server (``multiprocessing``'s ``forkserver``) is a
    process started once that imports :data:`PRELOAD`; each job is then a fork of it, which
    starts in milliseconds with pandas, pyarrow, scipy and calib loaded and runs on its own
    core. The server starts now, so that its imports (~1.5 s, on the other core) overlap with
    what the caller does next (Snakemake building its DAG); until they are done, one job at a
    time runs in a thread (:func:`_while_the_server_starts`), and the others wait for it or the
    server. A run that ends sooner stops it at its exit. With one BLAS thread per job, as in
    a thread.
    """
    global _PROCESSES
    if not enabled or not _main_is_safe():
        _PROCESSES = None
        return
    if _PROCESSES is not None:  # started already
        return
    import multiprocessing

    _PROCESSES = multiprocessing.get_context("forkserver")
    _start_server()


def _start_server() -> None:
    """Start the fork server of :func:`use_processes` (once): :data:`_READY` is set when its
    imports are done."""
    from multiprocessing import forkserver

    context = _PROCESSES
    # a child started from the console script runs it again as __mp_main__ (multiprocessing
    # does that for a main module given by path): its imports are then the server's, at once
    context.set_forkserver_preload([*PRELOAD, *(("snakemake.cli",) if _main_path() else ())])
    # the server, and every job forked from it, starts with one BLAS thread (numpy's OpenBLAS
    # reads these when it is loaded; threadpoolctl then covers scipy's own copy)
    saved = {k: os.environ.get(k) for k in _BLAS_VARIABLES}
    os.environ.update(dict.fromkeys(_BLAS_VARIABLES, "1"))
    try:
        with _quiet_stdio():
            forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    # _READY says when its imports are done; a no-op ends without waiting for them
    threading.Thread(target=_wait_until_ready, args=(context,), daemon=True, name="stage processes").start()


@contextlib.contextmanager
def _quiet_stdio() -> Iterator[None]:
    """Standard input, output and error on /dev/null for what is started inside.

    The fork server inherits them: on the run's own pipes it would hold them open until its
    imports are done (~1.5 s), and a caller reading them (``medrue run``, a test, the benchmark)
    would wait that long after a run that ended sooner. A stage process writes nothing there:
    its log is its file, its failure comes back through its pipe."""
    import sys

    for stream in (sys.stdout, sys.stderr):  # what is buffered still goes where it was meant to
        if stream is not None:
            stream.flush()
    devnull = os.open(os.devnull, os.O_RDWR)
    saved = [os.dup(fd) for fd in (0, 1, 2)]
    try:
        for fd in (0, 1, 2):
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, copy in zip((0, 1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def _main_path() -> str | None:
    """The file of the ``__main__`` module if Python was started with a script (not ``-m``)."""
    import sys

    main = sys.modules.get("__main__")
    if main is None or getattr(main, "__spec__", None) is not None:
        return None
    return getattr(main, "__file__", None)


def _main_is_safe() -> bool:
    """Whether a stage process may be started from this process's ``__main__``.

    multiprocessing runs a main module given by path again in each child, as ``__mp_main__``:
    harmless for ``python -m snakemake`` (not run again) and for the ``snakemake`` console
    script (its ``main()`` is under ``if __name__ == "__main__"``), but a script that calls
    Snakemake's ``main()`` at its top level would start it again. Jobs then run in threads."""
    path = _main_path()
    return path is None or Path(path).name == "snakemake"


def _ready() -> None:
    """The no-op job that finds out when the fork server has its imports."""


def _wait_until_ready(context: Any) -> None:
    # daemonic: a run that ends before the server's imports do (a no-op) does not wait for them
    try:
        process = context.Process(target=_ready, name="stage processes ready", daemon=True)
        process.start()
        process.join()
        if process.exitcode == 0:
            _READY.set()
    finally:
        _SETTLED.set()


#: set once the fork server can fork a stage process at once
_READY = threading.Event()
#: set once the server is ready or has failed to be (its imports raised: jobs run in threads)
_SETTLED = threading.Event()
#: how long a job waits for the fork server's imports or the thread slot (s) before it runs in a
#: thread of its own: the imports take ~1.5 s from the Snakefile's parse
SERVER_WAIT = 20.0


_BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class JobList(list):
    """A plain, picklable stand-in for Snakemake's named lists: items by index, names as
    attributes (``snakemake.input.session``, ``snakemake.input[0]``)."""

    def __init__(self, items: Iterable[Any] = (), names: Mapping[str, Any] | None = None) -> None:
        super().__init__(items)
        self._named = dict(names or {})
        for name, value in self._named.items():
            setattr(self, name, value)

    def __getitem__(self, key: Any) -> Any:
        return self._named[key] if isinstance(key, str) else super().__getitem__(key)

    def get(self, name: str, default: Any = None) -> Any:
        return self._named.get(name, default)

    def keys(self) -> list[str]:
        return list(self._named)

    def items(self) -> list[tuple[str, Any]]:
        return list(self._named.items())


def _plain(value: Any) -> Any:
    """``value`` with Snakemake's named lists and file objects made plain lists and strings."""
    if isinstance(value, str):
        return str(value)  # an IOFile is a str with flags, which a stage does not use
    names = getattr(value, "_names", None)
    if isinstance(value, list) and isinstance(names, dict):
        items = [_plain(v) for v in value]
        attrs = {n: items[i] if j is None else JobList(items[i:j]) for n, (i, j) in names.items()}
        return JobList(items, attrs)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if type(value) in (list, tuple):
        return type(value)(_plain(v) for v in value)
    return value


def _job(input: Any, output: Any, params: Any, wildcards: Any, log: Any) -> SimpleNamespace:
    return SimpleNamespace(input=input, output=output, params=params, wildcards=wildcards, log=log)


def _child(script: str, job: SimpleNamespace, conn: Any) -> None:
    """A job in a stage process: its outcome goes back through ``conn``."""
    try:
        _one_blas_thread()
        runpy.run_path(script, init_globals={"snakemake": job})
        outcome = None
    except SystemExit as exc:
        outcome = None if exc.code in (None, 0) else ("stage", str(exc.code))
    except BaseException as exc:  # a bug: its traceback, as it would propagate in a thread
        outcome = ("bug", "".join(traceback.format_exception(exc)))
    conn.send(outcome)
    conn.close()


class StageCrash(RuntimeError):
    """A stage process raised an exception other than a stage's clean failure: the message is
    its traceback."""


def _run_in_process(script: PathLike, job: SimpleNamespace) -> None:
    context = _PROCESSES
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(os.fspath(script), job, send), name=f"stage {Path(script).stem}")
    process.start()
    send.close()
    try:
        outcome = receive.recv()
    except EOFError:
        outcome = ("died", None)
    finally:
        receive.close()
        process.join()
    if outcome is None:
        return
    kind, message = outcome
    if kind == "stage":
        raise StageError(message)
    if kind == "bug":
        raise StageCrash(f"{Path(script).name} failed:\n{message}")
    raise StageCrash(
        f"the process of {Path(script).name} ended with exit code {process.exitcode} before it finished "
        "(killed, or out of memory?)"
    )


_IMPORTING = threading.Lock()
_IMPORTED = threading.Event()
#: the one job that runs in a thread of this process while the fork server imports
_THREAD_SLOT = threading.Lock()


def _import_stage_modules() -> None:
    """Import :data:`PRELOAD` once, before the first job in a thread runs its script.

    Two threads importing one package for the first time at once can see it half-initialised
    (importlib resolves a circular import between two threads by handing one the partial module:
    "cannot import name … from partially initialized module"); imported here, one thread at a
    time, every job finds them complete."""
    if _IMPORTED.is_set():
        return
    import importlib

    # and not while a job runs in the thread slot (:func:`_while_the_server_starts`), importing its own
    with _THREAD_SLOT, _IMPORTING:
        if not _IMPORTED.is_set():
            for name in PRELOAD:
                importlib.import_module(name)
            _IMPORTED.set()


def run_script(
    script: PathLike,
    input: Any = (),
    output: Any = (),
    params: Any = None,
    wildcards: Any = None,
    log: Any = (),
    *,
    thread_slot: bool = True,
) -> None:
    """Run a workflow script in this process, as one job of its rule.

    The script (``workflow/scripts/<rule>.py``: it unpacks ``snakemake.input``, ``.output``,
    ``.params``, ``.wildcards`` and ``.log`` and calls one stage) runs with those as its
    ``snakemake`` object, as Snakemake's ``script:`` would run it in a new process. It is the
    unit the rule's code version is computed from (:mod:`calib.runtime.codehash`), and what runs.

    Parameters
    ----------
    script : path-like
        The script to run.
    input, output, params, wildcards, log
        The job's, as a ``run:`` block has them (Snakemake's named lists).
    thread_slot : bool
        Whether the job may run in a thread while the fork server imports
        (:func:`_while_the_server_starts`). False for a job that nothing but the run's end
        waits for and that would import much of its own there (the recording's rerun-sdk):
        it waits for the server, and leaves the slot to the jobs of the critical path.

    Raises
    ------
    StageError
        When the stage stopped on a problem with its input (its ``SystemExit`` with a
        message); other exceptions propagate, with their traceback.
    """
    if _PROCESSES is not None and not thread_slot:
        _SETTLED.wait(SERVER_WAIT)
    elif _PROCESSES is not None and _while_the_server_starts(script, input, output, params, wildcards, log):
        return None
    if _PROCESSES is not None and _READY.is_set():
        return _run_in_process(script, _job(*(_plain(v) for v in (input, output, params, wildcards, log))))
    _import_stage_modules()
    _run_here(script, _job(input, output, params, wildcards, log))
    return None


def _run_here(script: PathLike, job: SimpleNamespace) -> None:
    """The job's script in this thread: a stage's clean failure as a :class:`StageError`."""
    _one_blas_thread()
    try:
        runpy.run_path(os.fspath(script), init_globals={"snakemake": job})
    except SystemExit as exc:
        if exc.code in (None, 0):
            return
        raise StageError(str(exc.code)) from None


def _while_the_server_starts(script: PathLike, *job: Any) -> bool:
    """Run the job here if the fork server is still importing and no other job is (True), or
    wait until it can fork the job (False; also when the server failed: then in threads).

    While the server imports :data:`PRELOAD` on one core, one job at a time runs in this
    process on the other, importing only what its stage needs: the first jobs (the ingests)
    need a fraction of it, and one at a time no two threads import the same module at once
    (:func:`_import_stage_modules`). A job finding the slot taken waits for the slot or the server,
    whichever comes first."""
    deadline = time.monotonic() + SERVER_WAIT
    while not _SETTLED.is_set() and time.monotonic() < deadline:
        if _THREAD_SLOT.acquire(timeout=0.02):
            try:
                if _SETTLED.is_set():
                    return False
                _run_here(script, _job(*job))
                return True
            finally:
                _THREAD_SLOT.release()
    return False
