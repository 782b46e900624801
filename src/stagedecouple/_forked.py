"""The toolkit's worker processes: its one pool, and a map over forked copies of this process.

:func:`pooled` is the pool every parallel part of the toolkit runs on (``reproduce``'s
sections, the sweep's local chunks): a :class:`concurrent.futures.ProcessPoolExecutor`
whose workers are forked, so that they start with the modules this process has imported
(numpy, scipy, matplotlib: no second start-up; copy-on-write), or spawned where this
process cannot fork safely (see below). Its results come back as each task ends; a worker
that dies breaks the pool (the executor never replaces it, waiting for ever for the task
it lost) and is :class:`WorkerDied`; however the caller leaves (the last result, an error,
Ctrl-C, or the generator closed), the workers still running are ended and reaped.

:func:`forked_map` is for searches that run a few independent pieces of seconds each
over state that is expensive to send or cannot be pickled (a closure):
the robust design's refinements share the scenario plants and the
step tester. A forked child starts with that state as it is, copy-on-write, and only
its results come back, pickled through a pipe. Where this process cannot fork safely
(no ``os.fork``; macOS, where a forked child of a process that has used the system's
frameworks may crash, which is why multiprocessing spawns there; or other Python threads
running, as in a server or a threaded test runner), or with one job, the items run here
in turn. A child in which ``fn`` raised has its items run again here, so that the error is
raised where the plain loop would raise it; a child that ended without its results (killed
by a signal: kill -9, the OOM killer; or exited) is :class:`WorkerDied`, never run again
here (the memory that killed it would kill this process too). Ctrl-C and any error here (a
fork refused among them) end and reap the children started (only those not reaped yet: a
child that ended is never signalled, its pid may be another process's) and close their pipes.

It is not a use of the pool: its fork-and-pipe keeps what the pool cannot, the first run
done in this process while the children run theirs, ``fn`` never pickled, the signal
that killed a child named, and no signal ever sent to a child that ended (with SIGCHLD
ignored the system reaps it at once and multiprocessing's process objects, which the pool
is made of, take a reaped child for a running one).

Every worker process of the toolkit (these children, and the pool's workers) dies with
the process that started it, however that one ends: :func:`die_with_parent`, called
first thing in the worker, has the kernel kill it when its parent dies (kill -9, the OOM
killer, a SIGHUP that the parent does not outlive), so no worker is left computing under
init. A worker that dies while its parent lives is
:class:`WorkerDied` in the parent (the command line's one line and exit 1).
:func:`worker_signals`, next in every worker, leaves Ctrl-C and SIGTERM to the parent and
keeps a SIGHUP that the run was started to ignore (``nohup``) ignored.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator, Sequence
from typing import TYPE_CHECKING, TypeVar

from stagedecouple._signals import signals_deferred

if TYPE_CHECKING:
    from concurrent.futures import Future
    from multiprocessing.process import BaseProcess

T = TypeVar("T")
R = TypeVar("R")

__all__ = ["WORKER_DIED", "WorkerDied", "die_with_parent", "forked_map", "pooled",
           "worker_signals"]

PR_SET_PDEATHSIG = 1
"""``prctl``'s option (linux/prctl.h): the signal this process gets when its parent dies."""

WORKER_DIED = ("a worker process died (killed by a signal, or by the system when out of "
               "memory); nothing was written")
"""What :func:`pooled` raises when one of its workers dies, unless told otherwise."""

TRACKER_WARNINGS = "ignore:resource_tracker:UserWarning"
"""A ``-W`` filter for the processes the pool spawns (multiprocessing's resource tracker
among them): interrupted, the pool ends its workers, and the tracker, which outlives the
command and shares its stderr, may warn after the command's last line that it cleaned up
what they left (``resource_tracker: There appear to be 2 leaked semaphore objects …``):
the cleaning is done, so only those lines are silenced."""

IN_FLIGHT = 2
"""Items submitted to :func:`pooled`'s workers at a time, per worker: enough to keep each
busy, while a sweep of a million chunks holds a few futures, not a million."""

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


def worker_signals() -> None:
    """Set a worker process's signals, next after :func:`die_with_parent`.

    Ctrl-C (SIGINT) is ignored: it is the parent's to handle, and the parent ends its
    workers. SIGTERM, with which a parent ends them, ends the worker at once (the default
    action, not an inherited handler: the command line's raises KeyboardInterrupt, a
    traceback in a worker). SIGHUP is the default action too, the worker ending with the
    terminal, unless it is ignored: a run started with it ignored (``nohup``) keeps it so
    in its workers, forked (which inherit it) or spawned (which get it across ``exec``).

    Examples
    --------
    In a forked child of a process that ignores SIGHUP:

    >>> hup = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    >>> pid = os.fork()
    >>> if pid == 0:
    ...     worker_signals()
    ...     os._exit(10 * (signal.getsignal(signal.SIGINT) is signal.SIG_IGN)
    ...              + (signal.getsignal(signal.SIGHUP) is signal.SIG_IGN))
    >>> os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    11
    >>> _ = signal.signal(signal.SIGHUP, hup)
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP") and signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
        signal.signal(signal.SIGHUP, signal.SIG_DFL)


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
    it, and apply it here). Where ``fn`` raises in a child, its run is done again here
    (and raises here, as the plain loop would).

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

    Raises
    ------
    WorkerDied
        A child ended without its results: killed by a signal (kill -9, the OOM killer),
        or exited (``os._exit`` in ``fn``).

    Examples
    --------
    >>> forked_map(lambda x: (x, os.getpid()), [1, 2, 3], jobs=1)[2][0]
    3
    """
    jobs = min(jobs, len(items))
    if jobs <= 1 or not can_fork():
        return [fn(item) for item in items]
    size = -(-len(items) // jobs)
    runs = [items[k:k + size] for k in range(0, len(items), size)]
    children: list[_Child] = []
    try:
        for run in runs[1:]:
            children.append(_start(fn, run, [child.read for child in children]))
        results = [fn(item) for item in runs[0]]
        for child, run in zip(children, runs[1:], strict=True):
            results += _collected(child, fn, run)
    finally:
        for child in children:
            _end(child)
    return results


def can_fork() -> bool:
    """Whether this process may fork workers: ``os.fork`` exists, not macOS (a forked child
    of a process that has used the system's frameworks may crash), and no other Python
    thread runs (a server, a threaded test runner: a lock one holds stays locked in the
    child).

    Examples
    --------
    >>> can_fork() == (hasattr(os, "fork") and sys.platform != "darwin"
    ...                and threading.active_count() == 1)
    True
    """
    return hasattr(os, "fork") and sys.platform != "darwin" and threading.active_count() == 1


def quiet_resource_tracker() -> None:
    """Have the processes spawned from here on take :data:`TRACKER_WARNINGS`: they are
    started with this interpreter's flags, ``-W`` options from ``sys.warnoptions`` among
    them (``subprocess._args_from_interpreter_flags``); this process's filters are not
    changed.

    Examples
    --------
    >>> saved = list(sys.warnoptions)
    >>> quiet_resource_tracker(); quiet_resource_tracker()
    >>> sys.warnoptions.count(TRACKER_WARNINGS)
    1
    >>> sys.warnoptions[:] = saved
    """
    if TRACKER_WARNINGS not in sys.warnoptions:
        sys.warnoptions.append(TRACKER_WARNINGS)


def pooled(
    fn: Callable[[T], R], items: Sequence[T], jobs: int, *,
    setup: Callable[[], None] | None = None, died: str = WORKER_DIED,
) -> Generator[tuple[int, R], None, None]:
    """``(i, fn(items[i]))`` as each ends, over up to ``jobs`` worker processes.

    The toolkit's one pool: the workers are forked where :func:`can_fork` (they start
    with this process's modules and data, copy-on-write), else spawned; each dies with
    this process (:func:`die_with_parent`) and leaves Ctrl-C to it
    (:func:`worker_signals`). The items are handed out in order, one at a time, to the
    first worker free (give the longest first), at most :data:`IN_FLIGHT` a worker
    submitted at once. ``fn`` and the items are pickled to the
    workers, the results back; an error ``fn`` raises in a worker is raised here. However
    the caller leaves the generator (its last result, an error, Ctrl-C, ``close``), the
    workers still running are ended (SIGTERM) and reaped, and the items not started are
    dropped; a Ctrl-C, SIGTERM or SIGHUP that comes while the pool shuts down is held back
    until it is shut down (:func:`~stagedecouple._signals.signals_deferred`).

    Parameters
    ----------
    fn : callable
        Of one item; it and its results must pickle (a module-level function, or a
        ``functools.partial`` of one).
    items : sequence
        The items, each pickled to the worker that takes it.
    jobs : int
        Worker processes at most (no more than the items).
    setup : callable, optional
        Called with no argument first in each worker, after the toolkit's own set-up
        (module-level, so that a spawned worker finds it).
    died : str, optional
        The one line of the :class:`WorkerDied` raised when a worker dies
        (default :data:`WORKER_DIED`).

    Yields
    ------
    tuple of (int, object)
        The item's index and ``fn`` of it, in the order they end.

    Raises
    ------
    WorkerDied
        A worker died while the pool ran (killed by a signal: kill -9, the OOM killer).

    Examples
    --------
    >>> sorted(pooled(abs, [-3, 2, -1], jobs=2))
    [(0, 3), (1, 2), (2, 1)]
    """
    import multiprocessing  # here: the command line imports this module, not a pool
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    if not items:
        return
    fork = can_fork()
    if not fork:
        quiet_resource_tracker()
    main = threading.current_thread() is threading.main_thread()
    # the workers are started by the submitting thread; the kernel's signal follows it
    size = max(1, min(jobs, len(items)))
    executor = ProcessPoolExecutor(
        max_workers=size, mp_context=multiprocessing.get_context("fork" if fork else "spawn"),
        initializer=_pool_worker, initargs=(os.getpid(), main, setup))
    others = set(multiprocessing.active_children())
    queue = iter(enumerate(items))
    futures: dict[Future[R], int] = {}

    def submit() -> None:  # the next item, if any; a broken pool refuses it
        for i, item in queue:
            try:
                futures[executor.submit(fn, item)] = i
            except BrokenProcessPool:
                raise WorkerDied(died) from None
            return

    ended = False
    try:
        for _ in range(IN_FLIGHT * size):
            submit()
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for future in done:
                i = futures.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise WorkerDied(died) from None
                submit()  # before the caller has the result: the workers are kept busy
                yield i, result
        ended = True
    finally:
        # a second Ctrl-C (or SIGTERM, SIGHUP) waits until the pool is shut down: cut short
        # before shutdown(wait=True), the executor is left to concurrent.futures' exit hook,
        # whose wakeup races its own close ('Exception ignored … Bad file descriptor')
        with signals_deferred():
            if not ended:  # the workers are ended, not waited for
                executor.shutdown(wait=False, cancel_futures=True)
                # the pool's (started by the first submits: all forked at the first, or
                # spawned one a submit until there are ``size``)
                _end_children(others)
            executor.shutdown(wait=True)
            if not ended:  # a worker the pool started while it was told to stop
                _end_children(others)


def _end_children(others: set[BaseProcess]) -> None:
    """Terminate and reap every child process but ``others`` (those from before the pool)."""
    import multiprocessing

    workers = [p for p in multiprocessing.active_children() if p not in others]
    for process in workers:
        if process.is_alive():
            process.terminate()
    for process in workers:
        process.join(timeout=5.0)
        if process.is_alive():  # SIGTERM not acted on (a worker still starting): SIGKILL
            process.kill()
            process.join()


def _pool_worker(parent: int, kernel: bool, setup: Callable[[], None] | None) -> None:
    """First thing in a pool's worker: it dies with ``parent`` (the kernel's signal only
    where the parent's main thread started it, a thread that lives as long as the parent),
    leaves Ctrl-C to it, then ``setup``."""
    die_with_parent(parent, kernel)
    worker_signals()
    if setup is not None:
        setup()


class _Child:
    """A forked child: its pid, the read end of its pipe, and whether it was reaped."""

    __slots__ = ("pid", "read", "reaped")

    def __init__(self, pid: int, read: int) -> None:
        self.pid = pid
        self.read = read
        self.reaped = False


def _start(fn: Callable[[T], R], run: Sequence[T], siblings: list[int]) -> _Child:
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
        return _Child(pid, read)
    try:  # the child: never returns
        die_with_parent(parent)
        worker_signals()  # Ctrl-C and SIGTERM the parent's; nohup's SIGHUP kept ignored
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


def _collected(child: _Child, fn: Callable[[T], R], run: Sequence[T]) -> list[R]:
    """A child's results, or ``fn`` over its run here if ``fn`` raised there.

    Raises :class:`WorkerDied` if the child ended without writing its report."""
    with os.fdopen(os.dup(child.read), "rb") as pipe:
        data = pipe.read()
    status = _reaped(child)  # the pipe closed: the child has ended, or is ending
    try:
        ok, results = pickle.loads(data)
    except Exception:  # nothing, or a part of it: the child died before it had written
        raise WorkerDied(_died(status)) from None
    if not ok:
        return [fn(item) for item in run]
    return list(results)


def _reaped(child: _Child) -> int | None:
    """Wait for ``child`` to end: its wait status, None if the system reaped it already
    (SIGCHLD ignored)."""
    try:
        status: int | None = os.waitpid(child.pid, 0)[1]
    except ChildProcessError:
        status = None
    child.reaped = True
    return status


def _died(status: int | None) -> str:
    """The one line of a child that ended without its results, from its wait status."""
    if status is None:
        how = "before it returned its results"
    elif os.WIFSIGNALED(status):
        number = os.WTERMSIG(status)
        try:
            name = signal.Signals(number).name
        except ValueError:
            name = f"signal {number}"
        how = f"killed by {name}: a kill, or the system when out of memory"
    else:
        how = f"exit code {os.waitstatus_to_exitcode(status)} before it returned its results"
    return f"a worker process died ({how}); nothing was written"


def _end(child: _Child) -> None:
    """End a child (done or not), reap it and close its pipe.

    Only a child not reaped yet is signalled: a reaped one's pid may be another process's
    by now. With SIGCHLD ignored the system reaps a child as it ends, so ``waitpid`` first
    asks, without waiting, whether the pid is still a child of ours that runs."""
    try:
        if not child.reaped and os.waitpid(child.pid, os.WNOHANG)[0] == 0:  # still running
            os.kill(child.pid, signal.SIGTERM)
            os.waitpid(child.pid, 0)
    except (ProcessLookupError, ChildProcessError):  # ended, and reaped by the system
        pass
    finally:
        child.reaped = True
        os.close(child.read)
