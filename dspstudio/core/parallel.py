"""One executor for chunked work: inline, local processes, or a Dask distributed cluster.

    results = run_chunks(fn, chunks, shared=data, workers=None, scheduler=None, progress=None)

calls `fn(shared, chunk)` for every chunk and returns the results in chunk order, whichever
backend ran them, so a run on a cluster gives exactly what a local run gives:

* `scheduler="tcp://HOST:PORT"`: a Dask distributed `Client` on that scheduler; `shared` is
  scattered to the workers once (broadcast), chunks are submitted as tasks;
* else `workers=1` (or a single chunk): inline in this process, no pickling;
* else a `ProcessPoolExecutor` of `workers` processes (default: all cores); each worker receives
  `shared` once through the pool initializer.

`fn` must be a module-level function (picklable). A scheduler that does not answer within
`connect_timeout` seconds is a DspError. `start_method` picks the multiprocessing start method
of the local pool (default: the platform's, fork on Linux; "spawn" or "forkserver" where the
parent holds threads that do not survive a fork, e.g. an initialised torch thread pool).
`progress(done, total, message)` is called as chunks finish, and on a local pool also every
`POLL_S` seconds while none does; a `Cancelled` raised there cancels the pending chunks and
propagates, so a cancel lands within that time even while a chunk runs for seconds (the robot
simulates one part per chunk).

Local workers die with the process that started them (even by kill -9), ignore Ctrl-C (the parent
handles it: it kills the workers and joins the pool before the KeyboardInterrupt goes on, so the
interpreter's exit finds no pool thread to trip over).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any

from dspstudio.errors import DspError
from dspstudio.progress import Progress

_SHARED: Any = None
POLL_S = 0.2  # a local pool calls progress at least this often, so a cancel is seen at once


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _init(shared: Any, parent: int) -> None:
    global _SHARED
    _SHARED = shared
    # Ctrl-C is the parent's business: it cancels the pool and stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)


def _die_with_parent(parent: int) -> None:
    """End this worker as soon as `parent` ends, however it ends: an orphan would go on
    computing and keep the store's files open."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    else:  # elsewhere a watchdog notices the new parent (the parent's death re-parents us)

        def watch(ppid: int = os.getppid()) -> None:
            while os.getppid() == ppid:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent and not _alive(parent):
        os._exit(1)  # the parent died before the death signal was set up: it would never come


def _alive(pid: int) -> bool:
    """Whether process `pid` exists and is not a zombie (killed, not yet reaped: `kill(pid, 0)`
    still succeeds on one, which once let a worker of a `kill -9`ed command live on)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return True  # no /proc (not Linux): kill(pid, 0) said it exists


@contextmanager
def _holding_ctrl_c() -> Iterator[None]:
    """Hold a Ctrl-C back while the block runs and raise it after: workers forked meanwhile must
    not inherit Python's KeyboardInterrupt handler (each would print a traceback), and the pool's
    clean-up must not be cut short. Only the main thread receives signals; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if held:
        raise KeyboardInterrupt


def _call(fn: Callable, chunk: Any) -> Any:
    return fn(_SHARED, chunk)


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def split(items: Sequence, n_chunks: int) -> list[list]:
    """Items in about n_chunks contiguous chunks of near-equal size (none empty)."""
    n_chunks = max(1, min(n_chunks, len(items)))
    bounds = [round(c * len(items) / n_chunks) for c in range(n_chunks + 1)]
    return [list(items[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")


def check_scheduler(address: str) -> str:
    """The Dask scheduler address as given, or a DspError naming what is wrong with it: a
    scheme Dask speaks, a host, and a port from 1 to 65535 (`tcp://10.0.0.5:8786`)."""
    from urllib.parse import urlsplit

    how = (f"--scheduler {address!r} is not a Dask scheduler address: give tcp://HOST:PORT "
           "(e.g. tcp://10.0.0.5:8786, what `dask scheduler` prints), or leave it out to run "
           "on this machine")  # fmt: skip
    if not address or any(c.isspace() for c in address) or "://" not in address:
        raise DspError(how)
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError:
        raise DspError(how) from None
    if (parts.scheme not in SCHEDULER_SCHEMES or not parts.hostname or port is None
            or not 0 < port < 65536 or parts.path not in ("", "/") or parts.query):
        raise DspError(how)
    return address


def run_chunks(
    fn: Callable[[Any, Any], Any],
    chunks: Sequence,
    shared: Any = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    message: str = "working",
    connect_timeout: float = 10.0,
    start_method: str | None = None,
) -> list:
    """Results of fn(shared, chunk) for every chunk, in chunk order (see the module doc)."""
    total = len(chunks)
    report = progress or (lambda done, total, message="": None)
    report(0, total, message)
    if scheduler:
        check_scheduler(scheduler)
        return _run_dask(fn, chunks, shared, scheduler, report, message, connect_timeout)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise DspError(f"--workers must be at least 1, got {n}")
    if n == 1 or total <= 1:
        out = []
        for c, chunk in enumerate(chunks):
            out.append(fn(shared, chunk))
            report(c + 1, total, message)
        return out
    results: list = [None] * total
    ctx = multiprocessing.get_context(start_method) if start_method else None
    finished = False
    ex = None
    try:
        with _holding_ctrl_c():  # the workers start at the first submit
            ex = ProcessPoolExecutor(
                max_workers=min(n, total), mp_context=ctx, initializer=_init,
                initargs=(shared, os.getpid()),
            )  # fmt: skip
            futs = {ex.submit(_call, fn, chunk): c for c, chunk in enumerate(chunks)}
        pending = set(futs)
        done_n = 0
        while pending:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for f in done:
                results[futs[f]] = f.result()
                done_n += 1
            report(done_n, total, message)
        finished = True
    finally:
        if ex is not None:
            _stop(ex, kill=not finished)
    return results


def _stop(ex: ProcessPoolExecutor, kill: bool) -> None:
    """Shut the pool down, killing its workers first when the work was cancelled, interrupted or
    failed. Always waits: a pool thread left running races the interpreter's exit (Python 3.11
    then prints a threading._shutdown traceback after Ctrl-C)."""
    with _holding_ctrl_c():
        if kill:
            for proc in list(getattr(ex, "_processes", {}).values()):
                proc.kill()
        ex.shutdown(wait=True, cancel_futures=True)


def _run_dask(fn, chunks, shared, scheduler, report, message, timeout) -> list:
    try:
        from distributed import Client, as_completed
    except ImportError as e:  # pragma: no cover - dask is a dependency
        raise DspError(
            "--scheduler needs dask[distributed]: pip install 'dask[distributed]'"
        ) from e
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise DspError(
            f"cannot reach the Dask scheduler at {scheduler}: start one "
            "(`dask scheduler` and `dask worker ADDRESS`) or leave out --scheduler"
        ) from e
    try:
        data = client.scatter(shared, broadcast=True)
        futs = [client.submit(fn, data, chunk, pure=False) for chunk in chunks]
        index = {f.key: c for c, f in enumerate(futs)}
        results: list = [None] * len(chunks)
        done_n = 0
        try:
            for f in as_completed(futs):
                results[index[f.key]] = f.result()
                done_n += 1
                report(done_n, len(chunks), message)
        except BaseException:
            client.cancel(futs)
            raise
        return results
    finally:
        client.close()
