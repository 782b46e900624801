"""Serving the explorer: a Bokeh server on the loopback interface only.

The socket is bound to 127.0.0.1 before the server is made, so ``port = 0``
takes any free port and the websocket origins allowed are exactly this
address and ``localhost`` at that port (a page of another site cannot drive
the explorer). No browser is opened unless asked. What Bokeh and tornado log
while serving (a refused connection, an error) reaches stderr as one line
``stagedecouple explore: …`` each; tornado's access log of answered requests
(4xx included) does not.
"""

from __future__ import annotations

import logging
import re
import sys
import webbrowser
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.server.server import BaseServer
from bokeh.server.tornado import BokehTornado
from bokeh.server.util import bind_sockets
from tornado.httpserver import HTTPServer
from tornado.ioloop import IOLoop

from stagedecouple.explore.app import make_document

__all__ = ["HOST", "serve"]

HOST = "127.0.0.1"
"""The one address the explorer listens on (loopback)."""

_REFUSED = re.compile(r"Refusing websocket connection from Origin '([^']*)'")


class _OneLine(logging.Handler):
    """Bokeh's and tornado's log records as one line each, in the tool's voice."""

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        refused = _REFUSED.match(text)
        if refused:  # Bokeh's advice (--allow-websocket-origin) is not ours to give
            text = (f"refused a websocket from {refused.group(1)}: only the explorer's own "
                    f"page (http://{HOST} or localhost at this port) may connect")
        sys.stderr.write(f"stagedecouple explore: {' '.join(text.split())}\n")


def _open(url: str) -> None:
    if not webbrowser.open(url):
        sys.stderr.write(f"stagedecouple explore: found no browser to open; open {url}\n")


@contextmanager
def _server_logs() -> Iterator[None]:
    """Route the web stack's warnings and errors through :class:`_OneLine` while serving."""
    handler = _OneLine(logging.WARNING)
    saved = []
    for name, level in (("bokeh", logging.WARNING), ("tornado", logging.WARNING),
                        ("tornado.access", logging.ERROR)):
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.level, logger.propagate))
        logger.handlers = [handler] if name != "tornado.access" else []
        logger.setLevel(level)
        logger.propagate = name == "tornado.access"  # its errors go up to "tornado"
    try:
        yield
    finally:
        for logger, handlers, level, propagate in saved:
            logger.handlers, logger.propagate = handlers, propagate
            logger.setLevel(level)


def serve(
    stage_path: str = "",
    port: int = 5006,
    *,
    open_browser: bool = False,
    ready: Callable[[str], None] | None = None,
) -> None:
    """Serve the explorer at ``http://127.0.0.1:PORT/`` until interrupted (Ctrl-C).

    Parameters
    ----------
    stage_path : str
        The stage file every session starts from; empty: Table I.
    port : int
        The TCP port, 0 for any free one.
    open_browser : bool
        Open the page in the system's browser once serving.
    ready : callable, optional
        Called with the page's address once the server listens.

    Examples
    --------
    >>> serve("tuned.toml", port=0, ready=print)  # doctest: +SKIP
    http://127.0.0.1:40917/
    """
    with _server_logs():
        _serve(stage_path, port, open_browser, ready)


def _serve(stage_path: str, port: int, open_browser: bool,
           ready: Callable[[str], None] | None) -> None:
    sockets, actual = bind_sockets(HOST, port)
    url = f"http://{HOST}:{actual}/"
    application = Application(FunctionHandler(partial(make_document, stage_path=stage_path)))
    tornado_app = BokehTornado(
        {"/": application},
        extra_websocket_origins=[f"{HOST}:{actual}", f"localhost:{actual}"],
        absolute_url=url.rstrip("/"),
    )
    http = HTTPServer(tornado_app)
    http.add_sockets(sockets)
    loop = IOLoop.current()
    server = BaseServer(loop, tornado_app, http)
    server.start()
    if ready is not None:
        ready(url)
    if open_browser:
        loop.add_callback(_open, url)
    try:
        loop.start()
    finally:
        server.stop()
        for s in sockets:
            s.close()
