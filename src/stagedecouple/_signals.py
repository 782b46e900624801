"""Interrupting signals held back while a few steps must not be cut short.

Below both of its users (io/atomic's folder replacement and _forked's pool shutdown), so
that neither layer imports the other.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["DEFERRED_SIGNALS", "signals_deferred"]

DEFERRED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                         if hasattr(signal, name))
"""The signals :func:`signals_deferred` holds back (Ctrl-C, SIGTERM, SIGHUP)."""


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP back until the block ends (then they are delivered).

    A handler that raises (KeyboardInterrupt) between steps that belong together would
    leave them half done: while the block runs, each of these signals that has a handler
    gets one that only notes it (Python runs handlers in the main thread, whichever thread
    the signal reached: a mask would not do), and at the end the handlers come back and
    what was noted is raised again, once a signal, in the order first received. Outside
    the main thread (no handler can be set there) it does nothing; a signal that is
    ignored, or has no Python handler, is left as it is.

    Examples
    --------
    >>> import os
    >>> try:
    ...     with signals_deferred():
    ...         os.kill(os.getpid(), signal.SIGINT)
    ...         print("the block ran to its end")
    ... except KeyboardInterrupt:
    ...     print("then Ctrl-C")
    the block ran to its end
    then Ctrl-C
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    saved = {}
    for number in DEFERRED_SIGNALS:
        handler = signal.getsignal(number)
        if handler in (signal.SIG_IGN, None):
            continue
        saved[number] = handler
        signal.signal(number, lambda received, frame: noted.append(received))
    try:
        yield
    finally:
        for number, handler in saved.items():
            signal.signal(number, handler)
        for number in dict.fromkeys(noted):
            signal.raise_signal(number)
