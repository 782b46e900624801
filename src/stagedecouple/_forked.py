"""A function over a few items, shared between this process and forked copies of it.

For searches that run a few independent pieces of seconds each over state that is
expensive to send (the robust design's refinements share the scenario plants and the
step tester): a forked child starts with that state as it is, copy-on-write, and only
its results come back, pickled through a pipe. Where this process cannot fork safely
(no ``os.fork``; macOS, where a forked child of a process that has used the system's
frameworks may crash, which is why multiprocessing spawns there; or other Python threads
running, as in a server or a threaded test runner), or with one job, the items run here
in turn. A child that fails has its items run again here, so that an error is raised
where the plain loop would raise it; Ctrl-C and any error here (a fork refused among
them) end and reap the children started and close their pipes.

Every worker process of the toolkit (these children, a sweep's joblib workers, the
report's section workers) dies with the process that started it, however that one ends:
:func:`die_with_parent`, called first thing in the worker, has the kernel kill it when its
parent dies (kill -9, the OOM killer, a SIGHUP that the parent does not outlive), so no
worker is left computing under init. A worker that dies while its parent lives is
:class:`WorkerDied` in the parent (the command line's one line and exit 1).
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

__all__ = ["WorkerDied", "die_with_parent", "forked_map"]

PR_SET_PDEATHSIG = 1
"""``prctl``'s option (linux/prctl.h): the signal this process gets when its parent dies."""

WATCH_INTERVAL_S = 0.5
"""Where the kernel cannot send the signal: how often a watchdog thread looks for the
parent, s (the most a worker outlives it)."""


class WorkerDied(RuntimeError):
    """A worker process died while its parent waited for it (killed: kill -9, the OOM killer).

    The message is one line: what died, and what is kept (a sweep's parts, for
    ``--resume``); the command line prints it and exits with code 1.

    Examples
    --------
    >>> str(WorkerDied("a worker process died"))
    'a worker process died'
    """


def die_with_parent(parent: int, kernel: bool = True) -> None:
    """Have this process killed (SIGKILL) as soon as the process ``parent`` dies.

    Called first in a worker process, with the pid its parent had before it started the
    worker. On Linux the kernel sends the signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``,
    kept across ``exec``): at once, whatever the worker is doing. If the parent died
    before the call (the worker is someone else's child already) the worker kills itself
    now. Elsewhere, where ``prctl`` is refused, or in a process forked by another thread
    than its parent's main one, a daemon thread looks every :data:`WATCH_INTERVAL_S`
    whether the worker's parent is still ``parent``: the kernel's signal follows the
    *thread* that forked, and a pool's thread that replaced a dead worker ends before the
    pool has ended its workers (multiprocessing's pool then waits for ever for a lock the
    killed replacement held). An exec'd worker (loky's) is taken as started by the main
    thread, or by a thread that outlives it (loky's executor's own).

    Parameters
    ----------
    parent : int
        The pid of the process whose death ends this one.
    kernel : bool, optional
        Whether the kernel may send the signal (default); False: the watchdog thread only,
        for workers exec'd by a pool whose own thread may start some (they cannot tell).

    Examples
    --------
    In a forked child, given the pid of this process before the fork:

    >>> me = os.getpid()
    >>> pid = os.fork()
    >>> if pid == 0:
    ...     die_with_parent(me)
    ...     os._exit(7)
    >>> os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    7
    """
    forked_by_main = threading.current_thread().name == "MainThread"  # as the fork left it
    if not (kernel and forked_by_main and _kernel_kills_with(parent)):
        threading.Thread(target=_watch, args=(parent,), name="die-with-parent",
                         daemon=True).start()
    if os.getppid() != parent:  # it died before the kernel was told
        _die()


def _kernel_kills_with(parent: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, SIGKILL)``; False where there is no such call."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):  # no libc symbol (a static or unusual build)
        return False


def _watch(parent: int) -> None:
    """The watchdog: kill this process once its parent is no longer ``parent``."""
    while os.getppid() == parent:
        time.sleep(WATCH_INTERVAL_S)
    _die()


def _die() -> None:
    """End this process at once, as the kernel's SIGKILL would (no clean-up, no output)."""
    if hasattr(signal, "SIGKILL"):
        os.kill(os.getpid(), signal.SIGKILL)
    os._exit(1)  # no SIGKILL (Windows)


def forked_map(fn: Callable[[T], R], items: Sequence[T], jobs: int) -> list[R]:
    """``[fn(item) for item in items]``, the items shared between up to ``jobs`` processes.

    The items are cut into at most ``jobs`` runs of consecutive items, of equal length but
    the last; this process runs the first, a forked child each of the others. ``fn``'s
    results must pickle; what else ``fn`` changes in a child stays in the child (return
    it, and apply it here).

    Parameters
    ----------
    fn : callable
        Of one item.
    items : sequence
        The items, in order.
    jobs : int
        Processes at most, this one included.

    Returns
    -------
    list
        ``fn`` of each item, in the items' order.

    Examples
    --------
    >>> forked_map(lambda x: (x, os.getpid()), [1, 2, 3], jobs=1)[2][0]
    3
    """
    jobs = min(jobs, len(items))
    if (jobs <= 1 or not hasattr(os, "fork") or sys.platform == "darwin"
            or threading.active_count() > 1):
        return [fn(item) for item in items]
    size = -(-len(items) // jobs)
    runs = [items[k:k + size] for k in range(0, len(items), size)]
    children: list[tuple[int, int]] = []
    try:
        for run in runs[1:]:
            children.append(_start(fn, run, [read for _, read in children]))
        results = [fn(item) for item in runs[0]]
        for (_, read), run in zip(children, runs[1:], strict=True):
            results += _collected(read, fn, run)
    finally:
        for pid, read in children:
            _end(pid, read)
    return results


def _start(fn: Callable[[T], R], run: Sequence[T], siblings: list[int]) -> tuple[int, int]:
    """Fork a child that runs ``fn`` over ``run`` and writes the pickled results.

    ``siblings`` are the read ends of the children already started, which the child closes.
    """
    parent = os.getpid()
    read, write = os.pipe()
    try:
        pid = os.fork()
    except BaseException:
        os.close(read)
        os.close(write)
        raise
    if pid:
        os.close(write)
        return pid, read
    try:  # the child: never returns
        die_with_parent(parent)
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's; it ends us
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGHUP, signal.SIG_DFL)  # not the command line's handler
        for fd in (read, *siblings):
            os.close(fd)
        data = pickle.dumps((True, [fn(item) for item in run]))
    except BaseException:  # the parent runs them again, and raises what they raise
        data = pickle.dumps((False, None))
    try:
        with os.fdopen(write, "wb") as pipe:
            pipe.write(data)
    finally:
        os._exit(0)


def _collected(read: int, fn: Callable[[T], R], run: Sequence[T]) -> list[R]:
    """A child's results, or ``fn`` over its run here if it failed (or wrote no results)."""
    with os.fdopen(os.dup(read), "rb") as pipe:
        data = pipe.read()
    try:
        ok, results = pickle.loads(data)
    except Exception:  # nothing, or a part of it: the child was killed
        ok = False
    if not ok:
        return [fn(item) for item in run]
    return list(results)


def _end(pid: int, read: int) -> None:
    """End a child (done or not), reap it and close its pipe."""
    try:
        os.kill(pid, signal.SIGTERM)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):  # reaped already (SIGCHLD ignored)
        pass
    finally:
        os.close(read)
